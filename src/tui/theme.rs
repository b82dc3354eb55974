//! Colour themes from `themes/*.toml` (dark, light, high-contrast ship embedded). A theme file
//! may hold only the keys it overrides; everything else comes from the dark defaults.
//! `NO_COLOR` (any non-empty value) drops every colour and keeps only bold/reverse cues.

use ratatui::style::{Color, Modifier, Style};
use serde::Deserialize;
use std::path::{Path, PathBuf};

pub const BUILTIN: [(&str, &str); 3] = [
    ("dark", include_str!("../../themes/dark.toml")),
    ("light", include_str!("../../themes/light.toml")),
    ("high-contrast", include_str!("../../themes/high-contrast.toml")),
];

#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
struct ThemeFile {
    name: Option<String>,
    text: Option<String>,
    dim: Option<String>,
    border: Option<String>,
    border_focused: Option<String>,
    title: Option<String>,
    accent: Option<String>,
    ok: Option<String>,
    warn: Option<String>,
    error: Option<String>,
    predicted: Option<String>,
    trail: Option<String>,
    goal: Option<String>,
    cursor: Option<String>,
    agent: Option<String>,
    status_bg: Option<String>,
    status_fg: Option<String>,
    bold: Option<bool>,
    phase_colors: Option<Vec<String>>,
}

/// Resolved styles used by every pane.
#[derive(Clone, Debug, PartialEq)]
pub struct Theme {
    pub name: String,
    pub text: Style,
    pub dim: Style,
    pub border: Style,
    pub border_focused: Style,
    pub title: Style,
    pub accent: Style,
    pub ok: Style,
    pub warn: Style,
    pub error: Style,
    pub predicted: Style,
    pub trail: Style,
    pub goal: Style,
    pub cursor: Style,
    pub agent: Style,
    pub status: Style,
    pub phases: Vec<Style>,
    pub colorless: bool,
}

/// Why a theme could not be used; the message names the file and the entry.
#[derive(Debug, thiserror::Error)]
pub enum ThemeError {
    #[error("no theme '{0}' (built-in: dark, light, high-contrast; or a .toml path)")]
    NotFound(String),
    #[error("{}: {source}", path.display())]
    Read { path: PathBuf, source: std::io::Error },
    #[error("{}theme: {message}", path.as_ref().map(|p| format!("{}: ", p.display())).unwrap_or_default())]
    Invalid { path: Option<PathBuf>, message: String },
}

impl ThemeError {
    fn in_file(self, file: &Path) -> Self {
        match self {
            ThemeError::Invalid { path: None, message } => ThemeError::Invalid { path: Some(file.into()), message },
            other => other,
        }
    }
}

fn invalid(message: impl Into<String>) -> ThemeError {
    ThemeError::Invalid { path: None, message: message.into() }
}

pub fn parse_color(s: &str) -> Result<Color, String> {
    let s = s.trim();
    if let Some(hex) = s.strip_prefix('#') {
        if hex.len() == 6
            && let Ok(v) = u32::from_str_radix(hex, 16)
        {
            return Ok(Color::Rgb((v >> 16) as u8, (v >> 8) as u8, v as u8));
        }
        return Err(format!("bad colour '{s}' (want #rrggbb)"));
    }
    Ok(match s.to_ascii_lowercase().replace(['-', '_', ' '], "").as_str() {
        "reset" | "default" => Color::Reset,
        "black" => Color::Black,
        "red" => Color::Red,
        "green" => Color::Green,
        "yellow" => Color::Yellow,
        "blue" => Color::Blue,
        "magenta" => Color::Magenta,
        "cyan" => Color::Cyan,
        "gray" | "grey" => Color::Gray,
        "darkgray" | "darkgrey" => Color::DarkGray,
        "lightred" => Color::LightRed,
        "lightgreen" => Color::LightGreen,
        "lightyellow" => Color::LightYellow,
        "lightblue" => Color::LightBlue,
        "lightmagenta" => Color::LightMagenta,
        "lightcyan" => Color::LightCyan,
        "white" => Color::White,
        _ => return Err(format!("unknown colour '{s}'")),
    })
}

impl Theme {
    /// The built-in dark theme.
    pub fn dark() -> Self {
        Self::from_toml(BUILTIN[0].1, false).expect("the built-in dark theme parses")
    }

    /// Built-in `name`, or a file path; `no_color` strips colours.
    pub fn load(name_or_path: &str, no_color: bool) -> Result<Self, ThemeError> {
        if let Some((_, src)) = BUILTIN.iter().find(|(n, _)| *n == name_or_path) {
            return Self::from_toml(src, no_color);
        }
        let mut candidates = vec![std::path::PathBuf::from(name_or_path)];
        if let Ok(dir) = std::env::current_dir() {
            candidates.push(dir.join("themes").join(format!("{name_or_path}.toml")));
        }
        for c in candidates {
            if c.is_file() {
                let src = std::fs::read_to_string(&c).map_err(|source| ThemeError::Read { path: c.clone(), source })?;
                return Self::from_toml(&src, no_color).map_err(|e| e.in_file(&c));
            }
        }
        Err(ThemeError::NotFound(name_or_path.into()))
    }

    pub fn load_path(path: &Path, no_color: bool) -> Result<Self, ThemeError> {
        Self::load(&path.to_string_lossy(), no_color)
    }

    /// Parses a (partial) theme over the dark defaults.
    pub fn from_toml(src: &str, no_color: bool) -> Result<Self, ThemeError> {
        let base: ThemeFile = toml::from_str(BUILTIN[0].1).map_err(|e| invalid(e.to_string()))?;
        let over: ThemeFile = toml::from_str(src).map_err(|e| invalid(e.to_string()))?;
        macro_rules! pick {
            ($f:ident) => {
                over.$f.clone().or(base.$f.clone()).unwrap_or_else(|| "reset".into())
            };
        }
        let bold = over.bold.or(base.bold).unwrap_or(false);
        let fg = |s: String| -> Result<Style, ThemeError> {
            if no_color {
                return Ok(Style::default());
            }
            let mut st = Style::default().fg(parse_color(&s).map_err(invalid)?);
            if bold {
                st = st.add_modifier(Modifier::BOLD);
            }
            Ok(st)
        };
        let status = if no_color {
            Style::default().add_modifier(Modifier::REVERSED)
        } else {
            Style::default()
                .fg(parse_color(&pick!(status_fg)).map_err(invalid)?)
                .bg(parse_color(&pick!(status_bg)).map_err(invalid)?)
        };
        let phases = over
            .phase_colors
            .clone()
            .or(base.phase_colors.clone())
            .unwrap_or_default()
            .into_iter()
            .map(fg)
            .collect::<Result<Vec<_>, _>>()?;
        let mut t = Theme {
            name: over.name.clone().or(base.name.clone()).unwrap_or_else(|| "custom".into()),
            text: fg(pick!(text))?,
            dim: fg(pick!(dim))?,
            border: fg(pick!(border))?,
            border_focused: fg(pick!(border_focused))?.add_modifier(Modifier::BOLD),
            title: fg(pick!(title))?.add_modifier(Modifier::BOLD),
            accent: fg(pick!(accent))?,
            ok: fg(pick!(ok))?,
            warn: fg(pick!(warn))?,
            error: fg(pick!(error))?.add_modifier(Modifier::BOLD),
            predicted: fg(pick!(predicted))?,
            trail: fg(pick!(trail))?,
            goal: fg(pick!(goal))?.add_modifier(Modifier::BOLD),
            cursor: fg(pick!(cursor))?.add_modifier(Modifier::BOLD),
            agent: fg(pick!(agent))?.add_modifier(Modifier::BOLD),
            status,
            phases: if phases.is_empty() { vec![Style::default()] } else { phases },
            colorless: no_color,
        };
        if no_color {
            t.cursor = t.cursor.add_modifier(Modifier::REVERSED);
        }
        Ok(t)
    }

    pub fn phase(&self, i: usize) -> Style {
        self.phases[i % self.phases.len()]
    }
}

/// True when `NO_COLOR` is set to a non-empty value (no-color.org).
pub fn no_color_env() -> bool {
    std::env::var_os("NO_COLOR").is_some_and(|v| !v.is_empty())
}
