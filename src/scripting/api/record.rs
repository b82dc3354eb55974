//! `Record`: a result or a step, with named, typo-checked fields.

use rhai::{Dynamic, Map};

/// A result or a step: named fields, read-only, typo-checked.
#[derive(Clone)]
pub struct Record {
    pub kind: String,
    pub map: Map,
}

impl Record {
    pub(crate) fn new(kind: &str) -> Self {
        Self { kind: kind.into(), map: Map::new() }
    }
    pub(crate) fn set(&mut self, k: &str, v: impl Into<Dynamic>) -> &mut Self {
        self.map.insert(k.into(), v.into());
        self
    }
}
