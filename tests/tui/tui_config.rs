//! Themes, NO_COLOR, keybinding files and key parsing.

use augur::tui::keys::{Action, Key, Keymap};
use augur::tui::theme::{BUILTIN, Theme, parse_color};
use ratatui::crossterm::event::{KeyCode, KeyEvent, KeyModifiers};
use ratatui::style::{Color, Style};

#[test]
fn the_three_shipped_themes_parse_and_differ() {
    let themes: Vec<Theme> = BUILTIN.iter().map(|(n, _)| Theme::load(n, false).unwrap()).collect();
    assert_eq!(themes.iter().map(|t| t.name.as_str()).collect::<Vec<_>>(), ["dark", "light", "high-contrast"]);
    assert_ne!(themes[0], themes[1]);
    assert_ne!(themes[1], themes[2]);
    // The theme files on disk are the ones embedded.
    for (n, src) in BUILTIN {
        let disk = std::fs::read_to_string(format!("{}/themes/{n}.toml", env!("CARGO_MANIFEST_DIR"))).unwrap();
        assert_eq!(disk, src);
    }
}

#[test]
fn partial_theme_overrides_only_its_keys() {
    let t = Theme::from_toml("name = \"mine\"\ngoal = \"#ff0000\"\n", false).unwrap();
    assert_eq!(t.goal.fg, Some(Color::Rgb(255, 0, 0)));
    assert_eq!(t.trail, Theme::dark().trail);
    assert!(Theme::from_toml("nonsense = 1", false).is_err());
    assert!(Theme::from_toml("goal = \"blurple\"", false).unwrap_err().to_string().contains("blurple"));
    assert!(parse_color("#12345").is_err());
    // A bad theme file is named with what is wrong in it; an unknown name lists the built-ins.
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("mine.toml");
    std::fs::write(&file, "goal = \"blurple\"\n").unwrap();
    let e = Theme::load(file.to_str().unwrap(), false).unwrap_err().to_string();
    assert!(e.starts_with(&format!("{}: theme: unknown colour 'blurple'", file.display())), "{e}");
    let e = Theme::load("solarized", false).unwrap_err().to_string();
    assert!(e.contains("no theme 'solarized'") && e.contains("built-in: dark, light, high-contrast"), "{e}");
}

#[test]
fn no_color_drops_every_colour() {
    let t = Theme::load("high-contrast", true).unwrap();
    for s in [t.text, t.goal, t.predicted, t.trail, t.status, t.border_focused, t.error] {
        assert_eq!(s.fg, None);
        assert_eq!(s.bg, None);
    }
    assert_ne!(t.cursor, Style::default(), "the cursor stays visible (reversed) without colour");
}

#[test]
fn keys_parse_and_files_override_defaults() {
    let k = Key::parse("Ctrl-c").unwrap();
    assert_eq!(k.code, KeyCode::Char('c'));
    assert!(k.mods.contains(KeyModifiers::CONTROL));
    assert_eq!(Key::parse("<Space>").unwrap().code, KeyCode::Char(' '));
    assert_eq!(Key::parse("F5").unwrap().code, KeyCode::F(5));
    assert!(Key::parse("nope").is_err());

    let mut m = Keymap::default();
    let q = KeyEvent::new(KeyCode::Char('q'), KeyModifiers::NONE);
    assert_eq!(m.action(&q), Some(Action::Quit));
    m.apply_toml("[keys]\nquit = \"Ctrl-q\"\nstep = [\"n\", \"Right\"]\n").unwrap();
    assert_eq!(m.action(&q), None);
    assert_eq!(m.action(&KeyEvent::new(KeyCode::Char('q'), KeyModifiers::CONTROL)), Some(Action::Quit));
    assert_eq!(m.action(&KeyEvent::new(KeyCode::Char('n'), KeyModifiers::NONE)), Some(Action::Step));
    assert_eq!(m.action(&KeyEvent::new(KeyCode::Right, KeyModifiers::NONE)), Some(Action::Step));
    assert_eq!(m.action(&KeyEvent::new(KeyCode::Char('s'), KeyModifiers::NONE)), None);
    // Shifted letters arrive as upper-case chars with SHIFT; they match the bare upper-case name.
    assert_eq!(m.action(&KeyEvent::new(KeyCode::Char('T'), KeyModifiers::SHIFT)), Some(Action::StopTrain));
    assert!(m.apply_toml("[keys]\nfly = \"x\"").unwrap_err().to_string().contains("fly"));
    // Every action has a unique snake_case name that round-trips.
    for &a in Action::ALL {
        assert_eq!(Action::from_name(a.name()), Some(a));
    }
}
