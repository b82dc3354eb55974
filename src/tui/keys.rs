//! Named actions and the keymap. Defaults below; a TOML file overrides any of them:
//!
//! ```toml
//! [keys]
//! quit = "Ctrl-q"            # one key
//! step = ["s", "Right"]      # or several
//! ```
//!
//! Key names: a character, or Enter, Esc, Tab, BackTab, Backspace, Space, Up, Down, Left,
//! Right, PageUp, PageDown, Home, End, Delete, F1..F12; prefixes `Ctrl-`, `Alt-`, `Shift-`.

use ratatui::crossterm::event::{KeyCode, KeyEvent, KeyModifiers};
use std::collections::HashMap;

macro_rules! actions {
    ($($variant:ident = $name:literal [$($key:literal),*] $help:literal;)*) => {
        /// Everything a key can do outside the REPL editor.
        #[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
        pub enum Action { $($variant,)* }
        impl Action {
            pub const ALL: &'static [Action] = &[$(Action::$variant,)*];
            /// The snake_case name used in keybinding files.
            pub fn name(self) -> &'static str { match self { $(Action::$variant => $name,)* } }
            pub fn help(self) -> &'static str { match self { $(Action::$variant => $help,)* } }
            pub fn from_name(s: &str) -> Option<Action> { match s { $($name => Some(Action::$variant),)* _ => None } }
            fn default_keys(self) -> &'static [&'static str] { match self { $(Action::$variant => &[$($key),*],)* } }
        }
    };
}

actions! {
    Quit = "quit" ["q"] "quit (asks when a job runs)";
    Interrupt = "interrupt" ["Ctrl-c"] "interrupt the running script or job";
    Help = "help" ["?"] "show / hide the key help";
    FocusNext = "focus_next" ["Tab"] "focus the next pane";
    FocusPrev = "focus_prev" ["BackTab"] "focus the previous pane";
    Zoom = "zoom" ["z"] "zoom the focused pane / unzoom";
    RotateLayout = "rotate_layout" ["L"] "cycle the layout";
    FocusRepl = "focus_repl" [":", "i"] "type in the REPL (Esc leaves)";
    PickEnv = "pick_env" ["e"] "pick an env from the registry";
    PickModel = "pick_model" ["m"] "pick a model from the registry";
    Compare = "compare" ["c"] "second model side by side / leave comparison";
    LoadCheckpoint = "load_checkpoint" ["o"] "load a checkpoint file";
    SaveCheckpoint = "save_checkpoint" ["w"] "save the trained model";
    Train = "train" ["t"] "start / pause training";
    StopTrain = "stop_train" ["T"] "stop the training job";
    Step = "step" ["s", "."] "step the rollout once";
    PlayPause = "play_pause" ["p", "Space"] "play / pause the rollout";
    Faster = "faster" ["+", "]"] "play faster";
    Slower = "slower" ["-", "["] "play slower";
    StepBack = "step_back" ["b", ","] "step back (env state restore)";
    Reset = "reset" ["r"] "reset with a new seed";
    CursorLeft = "cursor_left" ["h", "Left"] "move the goal cursor";
    CursorRight = "cursor_right" ["l", "Right"] "move the goal cursor";
    CursorUp = "cursor_up" ["k", "Up"] "move the goal cursor";
    CursorDown = "cursor_down" ["j", "Down"] "move the goal cursor";
    CursorRaise = "cursor_raise" ["K"] "raise the cursor (3-D goals)";
    CursorLower = "cursor_lower" ["J"] "lower the cursor (3-D goals)";
    SetGoal = "set_goal" ["g", "Enter"] "set the goal at the cursor";
    ScrollUp = "scroll_up" ["PageUp"] "scroll the log up";
    ScrollDown = "scroll_down" ["PageDown"] "scroll the log down";
}

/// A key with modifiers, normalised (Shift folded into upper-case characters).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct Key {
    pub code: KeyCode,
    pub mods: KeyModifiers,
}

impl Key {
    pub fn from_event(e: &KeyEvent) -> Self {
        let mut mods = e.modifiers & (KeyModifiers::CONTROL | KeyModifiers::ALT | KeyModifiers::SHIFT);
        let code = match e.code {
            KeyCode::Char(c) => {
                mods.remove(KeyModifiers::SHIFT);
                KeyCode::Char(if mods.contains(KeyModifiers::CONTROL) { c.to_ascii_lowercase() } else { c })
            }
            KeyCode::BackTab => {
                mods.remove(KeyModifiers::SHIFT);
                KeyCode::BackTab
            }
            c => c,
        };
        Self { code, mods }
    }

    pub fn parse(spec: &str) -> Result<Self, String> {
        let s = spec.trim().trim_start_matches('<').trim_end_matches('>');
        let mut mods = KeyModifiers::NONE;
        let mut rest = s;
        loop {
            let lower = rest.to_ascii_lowercase();
            if rest.len() > 1 && (lower.starts_with("ctrl-") || lower.starts_with("ctrl+")) {
                mods |= KeyModifiers::CONTROL;
                rest = &rest[5..];
            } else if rest.len() > 1 && (lower.starts_with("alt-") || lower.starts_with("alt+")) {
                mods |= KeyModifiers::ALT;
                rest = &rest[4..];
            } else if rest.len() > 1 && (lower.starts_with("shift-") || lower.starts_with("shift+")) {
                mods |= KeyModifiers::SHIFT;
                rest = &rest[6..];
            } else {
                break;
            }
        }
        let code = match rest.to_ascii_lowercase().as_str() {
            "enter" | "return" => KeyCode::Enter,
            "esc" | "escape" => KeyCode::Esc,
            "tab" => KeyCode::Tab,
            "backtab" => KeyCode::BackTab,
            "backspace" => KeyCode::Backspace,
            "space" => KeyCode::Char(' '),
            "up" => KeyCode::Up,
            "down" => KeyCode::Down,
            "left" => KeyCode::Left,
            "right" => KeyCode::Right,
            "pageup" => KeyCode::PageUp,
            "pagedown" => KeyCode::PageDown,
            "home" => KeyCode::Home,
            "end" => KeyCode::End,
            "delete" | "del" => KeyCode::Delete,
            f if f.len() >= 2 && f.starts_with('f') && f[1..].parse::<u8>().is_ok() => {
                KeyCode::F(f[1..].parse().unwrap())
            }
            _ => {
                let mut chars = rest.chars();
                match (chars.next(), chars.next()) {
                    (Some(c), None) => KeyCode::Char(c),
                    _ => return Err(format!("unknown key '{spec}'")),
                }
            }
        };
        let ev = KeyEvent::new(code, mods);
        Ok(Self::from_event(&ev))
    }

    pub fn label(&self) -> String {
        let mut s = String::new();
        if self.mods.contains(KeyModifiers::CONTROL) {
            s.push_str("C-");
        }
        if self.mods.contains(KeyModifiers::ALT) {
            s.push_str("M-");
        }
        match self.code {
            KeyCode::Char(' ') => s.push_str("Space"),
            KeyCode::Char(c) => s.push(c),
            KeyCode::F(n) => s.push_str(&format!("F{n}")),
            KeyCode::BackTab => s.push_str("S-Tab"),
            c => s.push_str(&format!("{c:?}")),
        }
        s
    }
}

#[derive(Clone, Debug)]
pub struct Keymap {
    map: HashMap<Key, Action>,
}

impl Default for Keymap {
    fn default() -> Self {
        let mut map = HashMap::new();
        for &a in Action::ALL {
            for k in a.default_keys() {
                map.insert(Key::parse(k).expect("default keys parse"), a);
            }
        }
        Self { map }
    }
}

impl Keymap {
    pub fn action(&self, e: &KeyEvent) -> Option<Action> {
        self.map.get(&Key::from_event(e)).copied()
    }

    /// The keys bound to `a`, sorted for display.
    pub fn keys_for(&self, a: Action) -> Vec<Key> {
        let mut v: Vec<Key> = self.map.iter().filter(|(_, x)| **x == a).map(|(k, _)| *k).collect();
        v.sort_by_key(|k| k.label());
        v
    }

    /// First key label for `a` (for hints), or "—".
    pub fn hint(&self, a: Action) -> String {
        let keys = self.keys_for(a);
        keys.iter()
            .find(|k| matches!(k.code, KeyCode::Char(_)))
            .or(keys.first())
            .map(|k| k.label())
            .unwrap_or_else(|| "—".into())
    }

    /// Applies a `[keys]` table: each named action gets exactly the listed keys (its defaults
    /// are dropped), and a key taken from another action moves here.
    pub fn apply_toml(&mut self, src: &str) -> Result<(), KeymapError> {
        let v: toml::Table = toml::from_str(src).map_err(|e| KeymapError::Toml(e.to_string()))?;
        let keys = match v.get("keys") {
            Some(toml::Value::Table(t)) => t.clone(),
            Some(_) => return Err(KeymapError::NotATable),
            None => v,
        };
        for (name, val) in keys {
            let a = Action::from_name(&name).ok_or_else(|| KeymapError::UnknownAction(name.clone()))?;
            let bad = |why: String| KeymapError::BadKeys { action: name.clone(), why };
            let specs: Vec<String> = match val {
                toml::Value::String(s) => vec![s],
                toml::Value::Array(xs) => xs
                    .into_iter()
                    .map(|x| x.as_str().map(String::from).ok_or_else(|| bad("keys must be strings".into())))
                    .collect::<Result<_, _>>()?,
                _ => return Err(bad("want a key or a list of keys".into())),
            };
            self.map.retain(|_, x| *x != a);
            for s in specs {
                self.map.insert(Key::parse(&s).map_err(bad)?, a);
            }
        }
        Ok(())
    }
}

/// Why a keybinding table was refused; the message names the action and the key.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum KeymapError {
    #[error("keys: {0}")]
    Toml(String),
    #[error("keys: [keys] must be a table")]
    NotATable,
    #[error("keys: unknown action '{0}' (`?` in the workbench lists them)")]
    UnknownAction(String),
    #[error("keys: {action}: {why}")]
    BadKeys { action: String, why: String },
}
