//! [`Net`]: what a model plugin implements; [`CandleModel`]: the adapter that makes a `Net` an
//! [`augur_plugin::Model`] (device, batch conversion, optimisers per phase, checkpoints).

use crate::init::seeded_var_builder;
use crate::layers::Ctx;
use crate::optim::{OptimConfig, Optimizer};
use augur_plugin::serde_json::{self, Value};
use augur_plugin::{Batch, Error, Model, ModelDescription, Result, Rng, TensorRef};
use candle_core::{DType, Device, Tensor};
use candle_nn::{VarBuilder, VarMap};
use std::collections::{BTreeMap, HashMap};

/// Parses a model's JSON config into `C` (declare it `#[serde(deny_unknown_fields)]`), turning
/// serde's message — which, for an unknown key, lists every valid key — into an
/// invalid-argument error prefixed with the model id.
pub fn parse_config<C: serde::de::DeserializeOwned>(model_id: &str, config: &Value) -> Result<C> {
    let config = if config.is_null() { Value::Object(Default::default()) } else { config.clone() };
    serde_json::from_value::<C>(config.clone()).map_err(|e| {
        let message = e.to_string();
        match offending_key::<C>(&config, &message) {
            Some(key) => Error::invalid(format!("{model_id} config: '{key}': {message}")),
            None => Error::invalid(format!("{model_id} config: {message}")),
        }
    })
}

/// The key whose value serde refused (an unknown enum variant, a string for a number), where
/// the message does not name it: the one key whose removal changes the error. serde_json's
/// errors carry no path, and configs have a few dozen keys, so trying each is cheap.
fn offending_key<C: serde::de::DeserializeOwned>(config: &Value, message: &str) -> Option<String> {
    let obj = config.as_object()?;
    if obj.keys().any(|k| message.contains(&format!("`{k}`"))) {
        return None;
    }
    obj.keys()
        .find(|key| {
            let mut without = obj.clone();
            without.remove(*key);
            serde_json::from_value::<C>(Value::Object(without)).map_err(|e| e.to_string()).err().as_deref()
                != Some(message)
        })
        .cloned()
}

/// `"cpu"` (default), `"cuda"` or `"cuda:N"` (the latter need the crate's `cuda` feature).
pub fn device_from_name(name: &str) -> Result<Device> {
    match name {
        "" | "cpu" => Ok(Device::Cpu),
        s if s == "cuda" || s.starts_with("cuda:") => {
            let ordinal: usize = s
                .strip_prefix("cuda:")
                .map(|n| n.parse())
                .transpose()
                .map_err(|_| Error::invalid(format!("bad device '{s}'")))?
                .unwrap_or(0);
            cuda_device(ordinal)
        }
        other => Err(Error::invalid(format!("unknown device '{other}' (use \"cpu\", \"cuda\" or \"cuda:N\")"))),
    }
}

#[cfg(feature = "cuda")]
fn cuda_device(ordinal: usize) -> Result<Device> {
    Device::new_cuda(ordinal).map_err(|e| Error::failed(format!("cannot open cuda:{ordinal}: {e}")))
}

#[cfg(not(feature = "cuda"))]
fn cuda_device(_ordinal: usize) -> Result<Device> {
    Err(Error::unsupported("this plugin was built without the `cuda` feature; use device \"cpu\""))
}

/// Batch fields as candle tensors on the model's device; every error names the field.
pub struct Inputs<'a> {
    batch: &'a Batch<'a>,
    device: Device,
}

impl<'a> Inputs<'a> {
    pub fn new(batch: &'a Batch<'a>, device: &Device) -> Self {
        Self { batch, device: device.clone() }
    }

    pub fn device(&self) -> &Device {
        &self.device
    }

    pub fn contains(&self, name: &str) -> bool {
        self.batch.fields.iter().any(|(n, _)| *n == name)
    }

    fn get(&self, name: &str, shape: &[usize]) -> Result<TensorRef<'a>> {
        let t = self.batch.get(name)?;
        if t.shape.len() != shape.len() || t.shape.iter().zip(shape).any(|(&g, &w)| g != w as i64) {
            return Err(Error::invalid(format!("field '{name}' has shape {:?}, expected {shape:?}", t.shape)));
        }
        Ok(t)
    }

    /// The leading dimension (batch size / number of contexts) of field `name`.
    pub fn leading_dim(&self, name: &str) -> Result<usize> {
        let t = self.batch.get(name)?;
        t.shape
            .first()
            .map(|&d| d as usize)
            .ok_or_else(|| Error::invalid(format!("field '{name}' is a scalar, expected a leading batch dimension")))
    }

    /// An f32 field of exactly `shape`.
    pub fn f32(&self, name: &str, shape: &[usize]) -> Result<Tensor> {
        let t = self.get(name, shape)?;
        let v = t.as_f32().map_err(|e| Error::invalid(format!("field '{name}': {e}")))?;
        if let Some(i) = v.iter().position(|x| !x.is_finite()) {
            return Err(Error::invalid(format!("field '{name}' has a non-finite value at flat index {i}")));
        }
        Ok(Tensor::from_slice(v, shape, &self.device)?)
    }

    /// A 0/1 mask field (bool, or f32 holding 0/1) of exactly `shape`, as an f32 tensor.
    pub fn mask(&self, name: &str, shape: &[usize]) -> Result<Tensor> {
        let t = self.get(name, shape)?;
        let v: Vec<f32> = match t.dtype {
            augur_plugin::abi::AugurDType::BOOL => {
                t.as_bool()?.iter().map(|&b| if b != 0 { 1.0 } else { 0.0 }).collect()
            }
            augur_plugin::abi::AugurDType::F32 => {
                t.as_f32()?.iter().map(|&b| if b != 0.0 { 1.0 } else { 0.0 }).collect()
            }
            other => return Err(Error::invalid(format!("field '{name}' is {}, expected bool", other.name()))),
        };
        Ok(Tensor::from_vec(v, shape, &self.device)?)
    }

    /// An i64 field of exactly `shape`.
    pub fn i64(&self, name: &str, shape: &[usize]) -> Result<Tensor> {
        let t = self.get(name, shape)?;
        let v = t.as_i64().map_err(|e| Error::invalid(format!("field '{name}': {e}")))?;
        Ok(Tensor::from_slice(v, shape, &self.device)?)
    }
}

/// The optimiser of one training phase: it updates the variables whose names start with one
/// of `var_prefixes` (e.g. `["encoder.", "decoder."]`); everything else stays frozen.
#[derive(Clone, Debug)]
pub struct PhaseOptimizer {
    pub phase: String,
    pub var_prefixes: Vec<String>,
    pub config: OptimConfig,
}

/// A scalar loss to minimise and extra metrics to report.
pub struct Loss {
    pub loss: Tensor,
    pub metrics: Vec<(String, f64)>,
}

/// A model in candle. `CandleModel` does the rest.
pub trait Net: Send + 'static {
    /// The description the host sees (its `config` is also written into checkpoints).
    fn describe(&self) -> ModelDescription;
    /// One optimiser per phase named in `describe`.
    fn optimizers(&self) -> Vec<PhaseOptimizer>;
    /// The loss of `phase` on a training batch; `ctx` is in training mode.
    fn loss(&self, phase: &str, batch: &Inputs, ctx: &mut Ctx) -> Result<Loss>;
    /// `[N, action_dim]` actions for the N contexts (eval mode).
    fn act(&self, context: &Inputs) -> Result<Tensor>;
    /// Named outputs; by default only `action`.
    fn predict(&self, context: &Inputs) -> Result<Vec<(String, Tensor)>> {
        Ok(vec![(augur_plugin::fields::predictions::ACTION.to_string(), self.act(context)?)])
    }
}

const STEP_TENSOR: &str = "_augur.step";
const RNG_TENSOR: &str = "_augur.rng";
const FORMAT: &str = "augur-nn/1";
/// Config keys that may differ between a checkpoint and the model loading it.
const RUNTIME_KEYS: &[&str] = &["device", "seed", "env_spec"];

/// A [`Net`] with its parameters, optimisers, step counter and dropout RNG; implements
/// [`augur_plugin::Model`].
pub struct CandleModel<N: Net> {
    pub net: N,
    id: String,
    description: ModelDescription,
    varmap: VarMap,
    device: Device,
    optims: Vec<(String, Optimizer)>,
    step: u64,
    rng: Rng,
    /// The parameters hold their moving averages (swapped in for inference, `OptimConfig::ema`).
    averaged: bool,
}

impl<N: Net> CandleModel<N> {
    /// One optimiser step of `phase` on `batch` (`Model::train_step`'s body, on the caller's pool lane).
    fn train_step_now(&mut self, phase: &str, batch: &Batch) -> Result<Vec<(String, f64)>> {
        let idx = self.optims.iter().position(|(p, _)| p == phase).ok_or_else(|| {
            let names: Vec<&str> = self.optims.iter().map(|(p, _)| p.as_str()).collect();
            Error::invalid(format!("unknown phase '{phase}' (this model trains {names:?})"))
        })?;
        self.use_averages(false)?;
        let inputs = Inputs::new(batch, &self.device);
        let out = {
            let mut ctx = Ctx::train(&mut self.rng);
            self.net.loss(phase, &inputs, &mut ctx)?
        };
        let loss = out.loss.to_dtype(DType::F64)?.to_scalar::<f64>()?;
        if !loss.is_finite() {
            return Err(Error::diverged(format!("phase '{phase}': loss is {loss}; no update made")));
        }
        let grads = out.loss.backward()?;
        let opt = &mut self.optims[idx].1;
        let stats = opt.step(&grads)?;
        self.step += 1;
        let mut metrics = vec![
            ("loss".to_string(), loss),
            ("grad_norm".to_string(), stats.grad_norm),
            ("lr".to_string(), opt.config.lr),
        ];
        metrics.extend(out.metrics);
        Ok(metrics)
    }

    /// Builds the net on `device` with parameters initialised from `seed` (see
    /// [`seeded_var_builder`]) and one optimiser per phase.
    pub fn new(
        id: &str,
        device: Device,
        seed: u64,
        build: impl FnOnce(VarBuilder<'static>) -> Result<N>,
    ) -> Result<Self> {
        let varmap = VarMap::new();
        let vb = seeded_var_builder(&varmap, seed, DType::F32, &device);
        let net = build(vb)?;
        if !device.is_cpu() {
            let _ = device.set_seed(seed);
        }
        let vars: BTreeMap<String, candle_core::Var> =
            varmap.data().lock().unwrap().iter().map(|(k, v)| (k.clone(), v.clone())).collect();
        if let Some(bad) = vars.keys().find(|k| k.starts_with("_augur.") || k.starts_with("optim.")) {
            return Err(Error::failed(format!("parameter name '{bad}' uses a reserved prefix (_augur. / optim.)")));
        }
        let description = net.describe();
        let mut optims = vec![];
        for p in net.optimizers() {
            let selected: Vec<(String, candle_core::Var)> = vars
                .iter()
                .filter(|(k, _)| p.var_prefixes.iter().any(|pre| k.starts_with(pre.as_str())))
                .map(|(k, v)| (k.clone(), v.clone()))
                .collect();
            if selected.is_empty() {
                return Err(Error::failed(format!("phase '{}' has no parameters under {:?}", p.phase, p.var_prefixes)));
            }
            optims.push((p.phase.clone(), Optimizer::new(p.config.clone(), selected)?));
        }
        Ok(Self {
            net,
            id: id.to_string(),
            description,
            varmap,
            device,
            optims,
            step: 0,
            rng: Rng::new(seed ^ 0x5EED_D80F_0000_0001),
            averaged: false,
        })
    }

    /// Puts the moving averages (`true`, for inference) or the raw parameters (`false`, for
    /// training) into the variables; nothing to do without an averaging optimiser.
    fn use_averages(&mut self, on: bool) -> Result<()> {
        if self.averaged != on {
            for (_, o) in &self.optims {
                o.swap_average()?;
            }
            self.averaged = on;
        }
        Ok(())
    }

    /// Whether some phase keeps a moving average of its parameters.
    pub fn has_averages(&self) -> bool {
        self.optims.iter().any(|(_, o)| o.has_average())
    }

    pub fn device(&self) -> &Device {
        &self.device
    }

    pub fn varmap(&self) -> &VarMap {
        &self.varmap
    }

    /// Training steps taken (all phases).
    pub fn steps(&self) -> u64 {
        self.step
    }

    /// Every parameter as `(name, values)`, sorted by name (for tests and inspection).
    pub fn parameters(&self) -> Vec<(String, Vec<f32>)> {
        let data = self.varmap.data().lock().unwrap();
        let mut out: Vec<(String, Vec<f32>)> = data
            .iter()
            .map(|(k, v)| (k.clone(), v.as_tensor().flatten_all().and_then(|t| t.to_vec1::<f32>()).unwrap_or_default()))
            .collect();
        out.sort_by(|a, b| a.0.cmp(&b.0));
        out
    }

    /// Parameter counts summed by the first component of their names (`encoder`, `policy`, …).
    pub fn parameter_counts_by_prefix(&self) -> BTreeMap<String, usize> {
        let mut out = BTreeMap::new();
        for (k, v) in self.varmap.data().lock().unwrap().iter() {
            *out.entry(k.split('.').next().unwrap_or("").to_string()).or_default() += v.elem_count();
        }
        out
    }

    fn expected_tensors(&self) -> Vec<(String, Vec<usize>, DType)> {
        let mut out: Vec<(String, Vec<usize>, DType)> =
            self.varmap.data().lock().unwrap().iter().map(|(k, v)| (k.clone(), v.dims().to_vec(), v.dtype())).collect();
        for (phase, o) in &self.optims {
            out.extend(o.state_shapes(&format!("optim.{phase}")));
        }
        out.push((STEP_TENSOR.into(), vec![1], DType::I64));
        out.push((RNG_TENSOR.into(), vec![32], DType::U8));
        out.sort_by(|a, b| a.0.cmp(&b.0));
        out
    }

    /// The checkpoint as a safetensors byte stream: parameters under their own names, optimiser
    /// state under `optim.{phase}.*`, `_augur.step` and `_augur.rng`; metadata `format`,
    /// `model_id` and `config` (the description's resolved config JSON).
    pub fn to_safetensors(&self) -> Result<Vec<u8>> {
        let cpu = Device::Cpu;
        let mut tensors: Vec<(String, Tensor)> = vec![];
        for (k, v) in self.varmap.data().lock().unwrap().iter() {
            tensors.push((k.clone(), v.as_tensor().to_device(&cpu)?));
        }
        for (phase, o) in &self.optims {
            for (k, t) in o.state_tensors(&format!("optim.{phase}"))? {
                tensors.push((k, t.to_device(&cpu)?));
            }
        }
        if self.averaged {
            // The averages are in the variables: save the raw parameters under their names.
            for (phase, o) in &self.optims {
                for name in o.var_names() {
                    let avg = format!("optim.{phase}.ema.{name}");
                    let i = tensors.iter().position(|(k, _)| k == name);
                    let j = tensors.iter().position(|(k, _)| *k == avg);
                    if let (Some(i), Some(j)) = (i, j) {
                        let t = tensors[i].1.clone();
                        tensors[i].1 = std::mem::replace(&mut tensors[j].1, t);
                    }
                }
            }
        }
        tensors.push((STEP_TENSOR.into(), Tensor::new(&[self.step as i64], &cpu)?));
        tensors.push((RNG_TENSOR.into(), Tensor::new(&self.rng.to_bytes(), &cpu)?));
        tensors.sort_by(|a, b| a.0.cmp(&b.0));
        let meta: HashMap<String, String> = [
            ("format".to_string(), FORMAT.to_string()),
            ("model_id".to_string(), self.id.clone()),
            ("config".to_string(), serde_json::to_string(&self.description.config)?),
        ]
        .into();
        safetensors::serialize(tensors.iter().map(|(k, t)| (k.as_str(), t)), Some(meta))
            .map_err(|e| Error::failed(format!("serialising checkpoint: {e}")))
    }

    /// Loads a stream written by [`to_safetensors`](Self::to_safetensors). Everything is checked
    /// before anything is changed: completeness, model id, config, and each tensor's name, dtype
    /// and shape (the error names the offending tensor).
    pub fn load_safetensors(&mut self, bytes: &[u8]) -> Result<()> {
        let st = safetensors::SafeTensors::deserialize(bytes)
            .map_err(|e| Error::invalid(diagnose_broken(bytes, &e.to_string())))?;
        let (_, header) = safetensors::SafeTensors::read_metadata(bytes)
            .map_err(|e| Error::invalid(format!("checkpoint header: {e}")))?;
        let meta = header.metadata().clone().unwrap_or_default();
        if meta.get("format").map(String::as_str) != Some(FORMAT) {
            return Err(Error::invalid(format!(
                "not an {FORMAT} checkpoint (metadata format = {:?})",
                meta.get("format")
            )));
        }
        match meta.get("model_id") {
            Some(id) if *id == self.id => {}
            other => {
                return Err(Error::invalid(format!("checkpoint is for model {other:?}, this model is '{}'", self.id)));
            }
        }
        let saved: Value = serde_json::from_str(meta.get("config").map(String::as_str).unwrap_or("null"))
            .map_err(|e| Error::invalid(format!("checkpoint config metadata is not JSON: {e}")))?;
        let diffs = config_differences(&saved, &self.description.config);
        if !diffs.is_empty() {
            return Err(Error::invalid(format!("checkpoint config differs from this model's: {}", diffs.join("; "))));
        }
        let expected = self.expected_tensors();
        let mut problems = vec![];
        for (name, shape, dtype) in &expected {
            match st.tensor(name) {
                Err(_) => problems.push(format!("tensor '{name}' is missing")),
                Ok(view) => {
                    if view.shape() != shape.as_slice() {
                        problems.push(format!(
                            "tensor '{name}' has shape {:?} in the checkpoint, the model expects {shape:?}",
                            view.shape()
                        ));
                    } else if format!("{:?}", view.dtype()) != format!("{:?}", dtype).to_uppercase() {
                        problems.push(format!(
                            "tensor '{name}' has dtype {:?} in the checkpoint, the model expects {dtype:?}",
                            view.dtype()
                        ));
                    }
                }
            }
        }
        let known: std::collections::HashSet<&str> = expected.iter().map(|(n, _, _)| n.as_str()).collect();
        let mut extra: Vec<&str> = st.names().into_iter().filter(|n| !known.contains(n)).collect();
        extra.sort();
        if !extra.is_empty() {
            problems.push(format!("unexpected tensor(s) {extra:?}"));
        }
        if !problems.is_empty() {
            let more = if problems.len() > 5 { format!(" (and {} more)", problems.len() - 5) } else { String::new() };
            problems.truncate(5);
            return Err(Error::invalid(format!("checkpoint does not match this model: {}{more}", problems.join("; "))));
        }
        use candle_core::safetensors::Load;
        let load = |name: &str| -> Option<Tensor> { st.tensor(name).ok().and_then(|v| v.load(&self.device).ok()) };
        let loaded = |name: &str| load(name).ok_or_else(|| Error::failed(format!("cannot read tensor '{name}'")));
        for (k, v) in self.varmap.data().lock().unwrap().iter() {
            v.set(&loaded(k)?)?;
        }
        for (phase, o) in self.optims.iter_mut() {
            o.load_state(&format!("optim.{phase}"), &load)?;
        }
        let cpu = Device::Cpu;
        self.step = st.tensor(STEP_TENSOR).map_err(|e| Error::failed(e.to_string()))?.load(&cpu)?.to_vec1::<i64>()?[0]
            .max(0) as u64;
        let rng: Vec<u8> =
            st.tensor(RNG_TENSOR).map_err(|e| Error::failed(e.to_string()))?.load(&cpu)?.to_vec1::<u8>()?;
        self.rng = Rng::from_bytes(&rng.try_into().map_err(|_| Error::invalid("rng state is not 32 bytes"))?);
        self.averaged = false;
        Ok(())
    }
}

/// Explains why a stream did not parse; for a cut-off stream, names the first tensor whose
/// data is incomplete.
fn diagnose_broken(bytes: &[u8], err: &str) -> String {
    let base = format!("checkpoint is not a complete safetensors stream ({} bytes): {err}", bytes.len());
    if bytes.len() < 8 {
        return format!("{base}; the 8-byte header length is cut off");
    }
    let n = u64::from_le_bytes(bytes[..8].try_into().unwrap()) as usize;
    let Some(header) = bytes.get(8..8usize.saturating_add(n)) else {
        return format!("{base}; the header ({n} bytes) is cut off");
    };
    let Ok(Value::Object(map)) = serde_json::from_slice::<Value>(header) else { return base };
    let have = bytes.len() - 8 - n;
    let mut cut: Vec<(u64, &String)> = map
        .iter()
        .filter(|(k, _)| *k != "__metadata__")
        .filter_map(|(k, v)| {
            let end = v.get("data_offsets")?.get(1)?.as_u64()?;
            (end as usize > have).then_some((end, k))
        })
        .collect();
    cut.sort();
    match cut.first() {
        Some((end, name)) => format!(
            "{base}; truncated: tensor '{name}' needs data up to byte {end}, only {have} data bytes are present"
        ),
        None => base,
    }
}

/// The config keys whose values differ. A key the checkpoint lacks was added to the plugin after
/// it was written: the writer behaved as that key's default, and a model built from the
/// checkpoint's config has the default too, so it is not a difference (a non-default value that
/// changes the network still fails the tensor check).
fn config_differences(saved: &Value, current: &Value) -> Vec<String> {
    let empty = serde_json::Map::new();
    let (a, b) = (saved.as_object().unwrap_or(&empty), current.as_object().unwrap_or(&empty));
    let mut keys: Vec<&String> = a.keys().collect();
    keys.sort();
    keys.into_iter()
        .filter(|k| !RUNTIME_KEYS.contains(&k.as_str()) && a.get(*k) != b.get(*k))
        .map(|k| {
            format!(
                "'{k}' is {} in the checkpoint, {} here",
                a.get(k).unwrap_or(&Value::Null),
                b.get(k).unwrap_or(&Value::Null)
            )
        })
        .collect()
}

impl<N: Net> Model for CandleModel<N> {
    fn describe(&self) -> ModelDescription {
        let mut d = self.description.clone();
        d.parameters = self.parameter_counts_by_prefix().into_iter().map(|(k, v)| (k, v as u64)).collect();
        d
    }

    fn train_step(&mut self, phase: &str, batch: &Batch) -> Result<Vec<(String, f64)>> {
        // On the training pool, whose workers yield to interactive work (act) in the same process.
        crate::pool::with_lane(crate::pool::Lane::Train, || self.train_step_now(phase, batch))
    }

    fn act(&mut self, context: &Batch, actions: &mut [f32]) -> Result<()> {
        self.use_averages(true)?;
        let a = self.net.act(&Inputs::new(context, &self.device))?;
        let v = a.flatten_all()?.to_vec1::<f32>()?;
        augur_plugin::expect_len("actions buffer", actions.len(), v.len())?;
        actions.copy_from_slice(&v);
        Ok(())
    }

    fn predict(&mut self, context: &Batch) -> Result<Vec<(String, augur_plugin::Tensor)>> {
        self.use_averages(true)?;
        let outs = self.net.predict(&Inputs::new(context, &self.device))?;
        outs.into_iter()
            .map(|(name, t)| {
                let shape = t.dims().iter().map(|&d| d as i64).collect();
                Ok((name, augur_plugin::Tensor::f32(shape, t.to_dtype(DType::F32)?.flatten_all()?.to_vec1::<f32>()?)))
            })
            .collect()
    }

    fn save(&self, out: &mut dyn std::io::Write) -> Result<()> {
        out.write_all(&self.to_safetensors()?)?;
        Ok(())
    }

    fn load(&mut self, input: &mut dyn std::io::Read) -> Result<()> {
        let mut bytes = vec![];
        input.read_to_end(&mut bytes)?;
        self.load_safetensors(&bytes)
    }
}

#[cfg(test)]
mod tests {
    use super::{config_differences, parse_config};
    use serde_json::json;

    #[derive(serde::Deserialize, Debug)]
    #[serde(deny_unknown_fields)]
    #[allow(dead_code)]
    struct Toy {
        k: usize,
        #[serde(default)]
        head: Option<Head>,
        #[serde(default)]
        lr: f64,
    }

    #[derive(serde::Deserialize, Debug)]
    #[serde(rename_all = "snake_case")]
    enum Head {
        Sample,
        Mode,
    }

    /// serde_json's errors carry no path: a refused value gets its key named; messages that
    /// already name one (unknown or missing keys) are left as they are.
    #[test]
    fn a_refused_value_is_reported_with_its_key() {
        let err = |v| parse_config::<Toy>("toy", &v).unwrap_err().to_string();
        let e = err(json!({"k": 3, "lr": 0.1, "head": "modee"}));
        assert!(e.contains("toy config: 'head': unknown variant `modee`, expected `sample` or `mode`"), "{e}");
        let e = err(json!({"k": 3, "lr": "fast"}));
        assert!(e.contains("'lr': invalid type: string \"fast\""), "{e}");
        let e = err(json!({"k": 3, "heads": 2}));
        assert!(e.contains("toy config: unknown field `heads`"), "{e}");
        let e = err(json!({"lr": 0.1}));
        assert!(e.contains("toy config: missing field `k`"), "{e}");
        assert!(parse_config::<Toy>("toy", &json!({"k": 1, "head": "mode"})).is_ok());
    }

    #[test]
    fn keys_added_after_a_checkpoint_are_not_differences_but_changed_or_unknown_keys_are() {
        let saved = json!({"k": 3, "hidden": 32, "device": "cpu"});
        let now = json!({"k": 3, "hidden": 32, "device": "cuda", "action_head": "tanh_mse"});
        assert!(config_differences(&saved, &now).is_empty(), "{:?}", config_differences(&saved, &now));
        let d = config_differences(&json!({"k": 3, "hidden": 64}), &now);
        assert_eq!(d, ["'hidden' is 64 in the checkpoint, 32 here"]);
        let d = config_differences(&json!({"k": 3, "hidden": 32, "gone": 1}), &now);
        assert_eq!(d, ["'gone' is 1 in the checkpoint, null here"]);
    }
}
