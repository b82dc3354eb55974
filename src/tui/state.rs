//! The workbench's UI state types: panes, sides of a comparison, modals, the REPL's text.
//! Data only: app.rs changes them, panes.rs draws them.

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
    pub lines: Vec<String>,
    pub row: usize,
    pub col: usize,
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
    pub(super) fn text(&self) -> String {
        self.lines.join("\n")
    }
    pub(super) fn set_text(&mut self, s: &str) {
        self.lines = s.split('\n').map(String::from).collect();
        if self.lines.is_empty() {
            self.lines.push(String::new());
        }
        self.row = self.lines.len() - 1;
        self.col = self.lines[self.row].chars().count();
    }
    pub(super) fn byte_col(&self) -> usize {
        let l = &self.lines[self.row];
        l.char_indices().nth(self.col).map(|(i, _)| i).unwrap_or(l.len())
    }
    /// The identifier (with dots) ending at the cursor.
    pub fn word_before_cursor(&self) -> String {
        let l = &self.lines[self.row][..self.byte_col()];
        let start =
            l.rfind(|c: char| !(c.is_alphanumeric() || c == '_' || c == '.' || c == ':')).map(|i| i + 1).unwrap_or(0);
        l[start..].to_string()
    }
}
