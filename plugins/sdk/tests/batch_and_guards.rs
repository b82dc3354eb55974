//! The SDK's thunks, driven through the raw ABI: batched stepping (parallel for large batches)
//! equals single stepping, size errors advance nothing, panics poison only their instance.

use augur_plugin::abi::*;
use augur_plugin::buffers::VecWriter;
use augur_plugin::serde_json::{Value, json};
use augur_plugin::{BoxSpace, Env, EnvRegistration, EnvSpec, Result, Step, SuccessMetric};

/// x' = x + a + id; panics when asked to step with a = 13.
struct Counter {
    x: f32,
    id: f32,
}

impl Env for Counter {
    fn spec(&self) -> EnvSpec {
        EnvSpec {
            id: "counter".into(),
            observation: BoxSpace::unbounded(1),
            action: BoxSpace::unbounded(1),
            goal: BoxSpace::unbounded(0),
            max_steps: 100,
            dt: 1.0,
            success: SuccessMetric { kind: "return".into(), threshold: None, score: String::new() },
            position_indices: vec![],
            state: false,
            render_text: false,
            extra: Value::Null,
            training_goal: None,
        }
    }
    fn reset(&mut self, seed: u64, _: &Value, obs: &mut [f32]) -> Result<Value> {
        self.id = seed as f32;
        self.x = 0.0;
        obs[0] = 0.0;
        Ok(json!({}))
    }
    fn step(&mut self, a: &[f32], obs: &mut [f32]) -> Result<Step> {
        assert!(a[0] != 13.0, "unlucky action");
        self.x += a[0] + self.id;
        obs[0] = self.x;
        Ok(Step { reward: self.x as f64, ..Default::default() })
    }
    fn set_goal(&mut self, _: &[f32]) -> Result<()> {
        Ok(())
    }
    fn goal(&self, _: &mut [f32]) -> Result<()> {
        Ok(())
    }
}

augur_plugin::export_plugin! {
    name: "sdk-test",
    version: "0",
    envs: [EnvRegistration::new("counter", "test", |_, _| Ok(Box::new(Counter { x: 0.0, id: 0.0 })))],
    models: [],
}

struct Envs {
    vt: &'static AugurEnvVtable,
    insts: Vec<AugurInstance>,
}

fn make(n: usize) -> Envs {
    // SAFETY: this test's own entry point returns its 'static descriptor, non-null since building it cannot panic.
    let d = unsafe { &*augur_plugin_entry() };
    // SAFETY: the plugin registers exactly one env factory, so the table's first entry exists and is 'static.
    let f = unsafe { &*d.env_factories };
    let mut vt: *const AugurEnvVtable = std::ptr::null();
    let insts = (0..n)
        .map(|i| {
            let mut inst = std::ptr::null_mut();
            // SAFETY: `f` is a 'static factory and `create` is [thread-safe]; the out pointers are live locals,
            // and a null error writer is allowed.
            let s = unsafe { (f.create)(f, AugurStr::EMPTY, &mut inst, &mut vt, std::ptr::null()) };
            assert_eq!(s, AugurStatus::OK);
            // SAFETY: `create` returned OK (asserted above), so `vt` points to the SDK's 'static env vtable.
            let vt = unsafe { &*vt };
            let mut o = [0.0f32];
            // SAFETY: `inst` is a fresh instance of `vt`; `o` outlives the call; null info/error writers are allowed.
            let s = unsafe {
                (vt.reset)(
                    inst,
                    i as u64,
                    AugurStr::EMPTY,
                    AugurF32Mut::from_slice(&mut o),
                    std::ptr::null(),
                    std::ptr::null(),
                )
            };
            assert_eq!(s, AugurStatus::OK);
            inst
        })
        .collect();
    // SAFETY: every test calls `make` with n > 0, so `create` ran and (asserted OK) wrote the 'static vtable.
    Envs { vt: unsafe { &*vt }, insts }
}

fn batch(e: &Envs, actions: &[f32]) -> (AugurStatus, Vec<f32>, String) {
    let n = e.insts.len();
    let mut obs = vec![0.0f32; n];
    let mut res = vec![AugurStepResult::default(); n];
    let mut err = VecWriter::new();
    // SAFETY: `insts` are distinct live instances of `e.vt`; `actions`, `obs`, `res` (n each) and `err` outlive
    // the call.
    let s = unsafe {
        (e.vt.step_batch)(
            e.insts.as_ptr(),
            n,
            AugurF32View::from_slice(actions),
            AugurF32Mut::from_slice(&mut obs),
            res.as_mut_ptr(),
            &err.as_abi(),
        )
    };
    for (o, r) in obs.iter().zip(&res) {
        if s == AugurStatus::OK {
            assert_eq!(*o as f64, r.reward);
        }
    }
    (s, obs, err.into_string_lossy())
}

#[test]
fn large_batches_match_single_steps_and_keep_order() {
    let n = 100;
    let e = make(n);
    let actions: Vec<f32> = (0..n).map(|i| i as f32 * 0.5 + 0.25).collect();
    let (s, obs, _) = batch(&e, &actions);
    assert_eq!(s, AugurStatus::OK);
    for i in 0..n {
        assert_eq!(obs[i], actions[i] + i as f32, "instance {i}");
    }
    let (_, obs2, _) = batch(&e, &actions);
    assert_eq!(obs2[7], 2.0 * (actions[7] + 7.0));
}

#[test]
fn a_size_error_advances_no_instance() {
    let e = make(20);
    let (s, _, msg) = batch(&e, &[1.0; 19]);
    assert_eq!(s, AugurStatus::INVALID_ARGUMENT);
    assert!(msg.contains("need 20 action values"), "{msg}");
    let (s, obs, _) = batch(&e, &[0.0; 20]);
    assert_eq!(s, AugurStatus::OK);
    assert_eq!(obs[5], 5.0, "the failed batch must not have stepped instance 5");
}

#[test]
fn a_panic_in_a_batch_poisons_that_instance_only() {
    let e = make(32);
    let mut actions = vec![0.0f32; 32];
    actions[20] = 13.0;
    let (s, _, msg) = batch(&e, &actions);
    assert_eq!(s, AugurStatus::PANIC);
    assert!(msg.contains("instance 20") && msg.contains("unlucky action"), "{msg}");
    let mut o = [0.0f32];
    let mut r = AugurStepResult::default();
    // SAFETY: `e.insts[i]` is a live instance of `e.vt`, used from this thread only; the action, `o` and `r` outlive
    // each call, and null writers are allowed.
    let step = |i: usize, o: &mut [f32], r: &mut AugurStepResult| unsafe {
        (e.vt.step)(
            e.insts[i],
            AugurF32View::from_slice(&[0.0]),
            AugurF32Mut::from_slice(o),
            r,
            std::ptr::null(),
            std::ptr::null(),
        )
    };
    assert_eq!(step(20, &mut o, &mut r), AugurStatus::POISONED);
    assert_eq!(step(3, &mut o, &mut r), AugurStatus::OK);
    // A wrong-sized action through the single-step thunk is an argument error.
    // SAFETY: `e.insts[3]` is live and unpoisoned; the action, `o` and `r` outlive the call; null writers are allowed.
    let s = unsafe {
        (e.vt.step)(
            e.insts[3],
            AugurF32View::from_slice(&[0.0, 1.0]),
            AugurF32Mut::from_slice(&mut o),
            &mut r,
            std::ptr::null(),
            std::ptr::null(),
        )
    };
    assert_eq!(s, AugurStatus::INVALID_ARGUMENT);
    for &i in &e.insts {
        // SAFETY: each instance of this test is destroyed exactly once, and none is used afterwards.
        unsafe { (e.vt.destroy)(i) };
    }
}
