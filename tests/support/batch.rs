//! Reading fields of a sampler [`Batch`] by name (panicking with the field's name when absent or
//! of another dtype).

use augur::data::sampler::Batch;
use augur_plugin::TensorData;

pub fn f32s<'a>(b: &'a Batch, name: &str) -> &'a [f32] {
    match &b.iter().find(|(n, _)| n == name).unwrap_or_else(|| panic!("no {name}")).1.data {
        TensorData::F32(v) => v,
        _ => panic!("{name} not f32"),
    }
}

pub fn bools<'a>(b: &'a Batch, name: &str) -> &'a [u8] {
    match &b.iter().find(|(n, _)| n == name).unwrap_or_else(|| panic!("no {name}")).1.data {
        TensorData::Bool(v) => v,
        _ => panic!("{name} not bool"),
    }
}

pub fn i64s<'a>(b: &'a Batch, name: &str) -> &'a [i64] {
    match &b.iter().find(|(n, _)| n == name).unwrap_or_else(|| panic!("no {name}")).1.data {
        TensorData::I64(v) => v,
        _ => panic!("{name} not i64"),
    }
}

pub fn shape(b: &Batch, name: &str) -> Vec<i64> {
    b.iter().find(|(n, _)| n == name).unwrap_or_else(|| panic!("no {name}")).1.shape.clone()
}
