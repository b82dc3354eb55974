//! The workbench's UI state types: panes, sides of a comparison, modals, the REPL's text.
//! Data only: app.rs changes them, panes.rs draws them.

use ratatui::style::{Modifier, Style};
use ratatui_textarea::TextArea;
use std::path::PathBuf;

#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Pane {
    Rollout,
    Predictions,
    Training,
    Log,
    Repl,
}

impl Pane {
    pub const ALL: [Pane; 5] = [Pane::Rollout, Pane::Predictions, Pane::Training, Pane::Log, Pane::Repl];
    pub fn title(self) -> &'static str {
        match self {
            Pane::Rollout => "Rollout",
            Pane::Predictions => "Predictions",
            Pane::Training => "Training",
            Pane::Log => "Log",
            Pane::Repl => "REPL",
        }
    }
}

#[derive(Clone, Debug, PartialEq)]
pub enum PickKind {
    Env,
    Model,
    /// The second model of a side-by-side comparison.
    Compare,
}

/// One side of the rollout pane: the first model (A) or the comparison model (B).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Side {
    A,
    B,
}

#[derive(Clone, Debug, PartialEq)]
pub enum Modal {
    Picker {
        kind: PickKind,
        items: Vec<(String, String)>,
        selected: usize,
    },
    Prompt {
        title: String,
        input: String,
        purpose: PromptPurpose,
    },
    ConfirmQuit(String),
    Help,
    /// A mask as the encoder sees it (`show(mask)`): rows of kept (true) / hidden history steps.
    Mask {
        label: String,
        rows: Vec<Vec<bool>>,
    },
}

#[derive(Clone, Debug, PartialEq)]
pub enum PromptPurpose {
    LoadCheckpoint,
    SaveCheckpoint,
}

#[derive(Clone, Debug, PartialEq)]
pub enum ReplKind {
    Input,
    Value,
    Error,
    Print,
}

pub struct Repl {
    /// The input being edited (a maintained multi-line editor widget: selection, undo/redo,
    /// word moves, paste); history, completion and submission are the workbench's.
    pub editor: TextArea<'static>,
    pub history: Vec<String>,
    pub hist_pos: Option<usize>,
    pub output: Vec<(ReplKind, String)>,
    pub completions: Vec<String>,
    pub next_id: u64,
    pub running: Option<u64>,
    pub history_path: Option<PathBuf>,
    pub engine: String,
}

impl Repl {
    /// A fresh, empty editor with the workbench's look (reversed cursor, no cursor-line underline).
    pub fn new_editor() -> TextArea<'static> {
        let mut t = TextArea::default();
        t.set_cursor_line_style(Style::default());
        t.set_cursor_style(Style::default().add_modifier(Modifier::REVERSED));
        t
    }
    /// The input's lines (at least one).
    pub fn lines(&self) -> &[String] {
        self.editor.lines()
    }
    /// The cursor's (row, column), the column in characters.
    pub fn cursor(&self) -> (usize, usize) {
        let c = self.editor.cursor();
        (c.0, c.1)
    }
    pub(super) fn text(&self) -> String {
        self.editor.lines().join("\n")
    }
    /// Replaces the input (history recall), the cursor at its end.
    pub(super) fn set_text(&mut self, s: &str) {
        let mut t = Self::new_editor();
        t.insert_str(s);
        self.editor = t;
    }
    /// The identifier (with dots) ending at the cursor.
    pub fn word_before_cursor(&self) -> String {
        let (row, col) = self.cursor();
        let line = &self.lines()[row];
        let l: &str = &line[..line.char_indices().nth(col).map(|(i, _)| i).unwrap_or(line.len())];
        let start =
            l.rfind(|c: char| !(c.is_alphanumeric() || c == '_' || c == '.' || c == ':')).map(|i| i + 1).unwrap_or(0);
        l[start..].to_string()
    }
}
