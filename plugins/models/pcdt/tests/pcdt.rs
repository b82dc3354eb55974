//! PCDT behaviour tests on tiny configs (hidden 32, k 4, L 4).

use augur_model_pcdt::{PHASE_AUTOENCODER, PHASE_POLICY, PcdtConfig, build, parameter_counts};
use augur_nn::{CandleModel, Ctx};
use augur_plugin::serde_json::{Value, json};
use augur_plugin::{Batch, Model, Tensor, TensorData};
use candle_core::Device;

const K: usize = 4;
const L: usize = 4;
const O: usize = 4;
const A: usize = 2;
const G: usize = 2;
const H: usize = 32;

fn tiny(extra: Value) -> Value {
    let mut c = json!({
        "observation_dim": O, "action_dim": A, "goal_dim": G,
        "k": K, "L": L, "hidden": H, "policy_layers": 2, "seed": 7,
    });
    for (key, v) in extra.as_object().unwrap() {
        c[key] = v.clone();
    }
    c
}

fn f32t(shape: &[usize], data: Vec<f32>) -> Tensor {
    assert_eq!(shape.iter().product::<usize>(), data.len());
    Tensor::f32(shape.iter().map(|&d| d as i64).collect(), data)
}

fn boolt(shape: &[usize], data: Vec<u8>) -> Tensor {
    Tensor { shape: shape.iter().map(|&d| d as i64).collect(), data: TensorData::Bool(data) }
}

fn batch<'a>(items: &'a [(String, Tensor)]) -> Batch<'a> {
    Batch { fields: items.iter().map(|(n, t)| (n.as_str(), t.view())).collect() }
}

/// A toy trajectory for window `w`: state at time t (0-based from the window start).
fn state(w: usize, t: usize) -> [f32; O] {
    let phi = 2.0 * std::f32::consts::PI * w as f32 / 64.0;
    let x = phi + 0.3 * t as f32;
    [x.sin(), x.cos(), 0.5 * (2.0 * phi + 0.2 * t as f32).sin(), 0.1 * t as f32 - 0.4]
}

fn action(w: usize, t: usize) -> [f32; A] {
    let phi = 2.0 * std::f32::consts::PI * w as f32 / 64.0;
    [0.8 * (phi + 0.3 * t as f32).sin(), 0.5 * (2.0 * phi).cos()]
}

/// 64 windows with full history and future (all valid, all kept).
fn toy_dataset(n: usize) -> Vec<(String, Tensor)> {
    let (mut s, mut f, mut a, mut g) = (vec![], vec![], vec![], vec![]);
    for w in 0..n {
        for t in 0..K {
            s.extend(state(w, t));
            a.extend(action(w, t));
        }
        for t in K..K + L {
            f.extend(state(w, t));
        }
        let phi = 2.0 * std::f32::consts::PI * w as f32 / 64.0;
        g.extend([phi.cos(), phi.sin()]);
    }
    vec![
        ("states".into(), f32t(&[n, K, O], s)),
        ("valid".into(), boolt(&[n, K], vec![1; n * K])),
        ("keep".into(), boolt(&[n, K], vec![1; n * K])),
        ("goals".into(), f32t(&[n, G], g)),
        ("future_states".into(), f32t(&[n, L, O], f)),
        ("future_valid".into(), boolt(&[n, L], vec![1; n * L])),
        ("actions".into(), f32t(&[n, K, A], a)),
    ]
}

fn get<'a>(items: &'a mut [(String, Tensor)], name: &str) -> &'a mut Tensor {
    &mut items.iter_mut().find(|(n, _)| n == name).unwrap().1
}

fn f32_mut(t: &mut Tensor) -> &mut Vec<f32> {
    match &mut t.data {
        TensorData::F32(v) => v,
        _ => panic!("not f32"),
    }
}

fn bool_mut(t: &mut Tensor) -> &mut Vec<u8> {
    match &mut t.data {
        TensorData::Bool(v) => v,
        _ => panic!("not bool"),
    }
}

fn predict_map(m: &mut CandleModel<augur_model_pcdt::Pcdt>, items: &[(String, Tensor)]) -> Vec<(String, Vec<f32>)> {
    m.predict(&batch(items)).unwrap().into_iter().map(|(n, t)| (n, t.as_f32().unwrap().to_vec())).collect()
}

fn output<'a>(p: &'a [(String, Vec<f32>)], name: &str) -> &'a [f32] {
    &p.iter().find(|(n, _)| n == name).unwrap().1
}

fn overfit(phase: &str, config: Value, max_steps: usize) {
    let mut m = build(&config).unwrap();
    let data = toy_dataset(64);
    let b = batch(&data);
    let mut first = None;
    let mut last = f64::INFINITY;
    for _ in 0..max_steps {
        let metrics = m.train_step(phase, &b).unwrap();
        last = metrics.iter().find(|(n, _)| n == "loss").unwrap().1;
        let f = *first.get_or_insert(last);
        if last < 0.01 * f {
            return;
        }
    }
    panic!("{phase}: loss {last} did not fall below 1% of its initial {}", first.unwrap());
}

#[test]
fn autoencoder_overfits_a_toy_dataset() {
    overfit(PHASE_AUTOENCODER, tiny(json!({"ae_lr": 3e-3, "ae_dropout": 0.0})), 3000);
}

#[test]
fn policy_overfits_its_actions() {
    overfit(PHASE_POLICY, tiny(json!({"policy_lr": 3e-3, "policy_dropout": 0.0})), 3000);
}

#[test]
fn policy_is_causal_bit_exactly() {
    for extra in [json!({}), json!({"action_tokens": false}), json!({"policy_norm": "pre", "policy_final_norm": true})]
    {
        let m = build(&tiny(extra.clone())).unwrap();
        let dev = Device::Cpu;
        let cond = candle_core::Tensor::randn(0f32, 1.0, (2, K, H), &dev).unwrap();
        let states = candle_core::Tensor::randn(0f32, 1.0, (2, K, O), &dev).unwrap();
        let actions = candle_core::Tensor::randn(0f32, 1.0, (2, K, A), &dev).unwrap();
        let valid = candle_core::Tensor::ones((2, K), candle_core::DType::F32, &dev).unwrap();
        let p = &m.net.policy;
        let run = |c: &candle_core::Tensor, s: &candle_core::Tensor, a: &candle_core::Tensor| {
            p.head(c, s, Some(a), None, &valid, &mut Ctx::eval()).unwrap().to_vec3::<f32>().unwrap()
        };
        let base = run(&cond, &states, &actions);
        for t in 0..K - 1 {
            // Perturb everything after s_t: a_t, and z/s/a at steps > t.
            let bump = |x: &candle_core::Tensor, from: usize| {
                let mut v = x.to_vec3::<f32>().unwrap();
                for row in v.iter_mut() {
                    for step in row.iter_mut().skip(from) {
                        for e in step.iter_mut() {
                            *e += 1.5;
                        }
                    }
                }
                candle_core::Tensor::new(v, &dev).unwrap()
            };
            let out = run(&bump(&cond, t + 1), &bump(&states, t + 1), &bump(&actions, t));
            for r in 0..2 {
                for i in 0..=t {
                    assert_eq!(base[r][i], out[r][i], "{extra}: step {i} changed when perturbing after {t}");
                }
                assert_ne!(base[r][t + 1], out[r][t + 1]);
            }
        }
    }
}

/// Host-style rollout windows over one trajectory of length T: the window for step t holds
/// s_{t-k+1..t}, left-padded (valid 0) before the episode start.
fn rollout_context(traj: &[[f32; O]], t: usize) -> Vec<(String, Tensor)> {
    let (mut s, mut v) = (vec![], vec![]);
    for i in 0..K {
        let time = t as i64 - (K - 1 - i) as i64;
        if time < 0 {
            s.extend([0.0; O]);
            v.push(0);
        } else {
            s.extend(traj[time as usize]);
            v.push(1);
        }
    }
    vec![
        ("states".into(), f32t(&[1, K, O], s)),
        ("valid".into(), boolt(&[1, K], v.clone())),
        ("keep".into(), boolt(&[1, K], v)),
        ("goals".into(), f32t(&[1, G], vec![0.3, -0.2])),
        ("actions".into(), f32t(&[1, K, A], vec![0.1; K * A])),
    ]
}

/// At an episode's first steps the window is padded (`valid` false). Here the padding slots
/// hold the episode's *later* states s_{t+1}, s_{t+2}, ...: a model that read padded slots
/// would see the future, so its codes and action would change. A positive control shows the
/// comparison can fail: changing s_t, inside the window, does move them.
#[test]
fn inference_codes_never_see_states_after_t() {
    for extra in [json!({}), json!({"masked_tokens": "zero"}), json!({"latent_encoding": "causal"})] {
        let mut m = build(&tiny(extra.clone())).unwrap();
        let traj: Vec<[f32; O]> = (0..8).map(|t| state(3, t)).collect();
        for t in 0..K - 1 {
            let clean = predict_map(&mut m, &rollout_context(&traj, t));
            let mut leaky = rollout_context(&traj, t);
            let pad = K - 1 - t;
            for slot in 0..pad {
                let future = traj[t + 1 + slot];
                f32_mut(get(&mut leaky, "states"))[slot * O..(slot + 1) * O].copy_from_slice(&future);
            }
            let leaked = predict_map(&mut m, &leaky);
            for name in ["latents", "action"] {
                assert_eq!(output(&clean, name), output(&leaked, name), "{extra}: {name} at t={t} saw a later state");
            }
            let mut moved = traj.clone();
            moved[t] = [9.0, -9.0, 4.0, 2.0];
            let control = predict_map(&mut m, &rollout_context(&moved, t));
            for name in ["latents", "action"] {
                assert_ne!(output(&clean, name), output(&control, name), "{extra}: {name} at t={t} ignores s_t");
            }
        }
    }
}

#[test]
fn causal_latent_encoding_hides_later_window_states() {
    let mut m = build(&tiny(json!({"latent_encoding": "causal"}))).unwrap();
    let base = toy_dataset(2);
    let z0 = predict_map(&mut m, &base);
    let mut pert = base.clone();
    // Perturb s_2 of both windows: z_0, z_1 must not move; z_2 must.
    for w in 0..2 {
        for e in 0..O {
            f32_mut(get(&mut pert, "states"))[(w * K + 2) * O + e] += 2.0;
        }
    }
    let z1 = predict_map(&mut m, &pert);
    let (a, b) = (output(&z0, "latents"), output(&z1, "latents"));
    for w in 0..2 {
        let at = |z: &[f32], i: usize| z[(w * K + i) * H..(w * K + i + 1) * H].to_vec();
        assert_eq!(at(a, 0), at(b, 0));
        assert_eq!(at(a, 1), at(b, 1));
        assert_ne!(at(a, 2), at(b, 2));
    }
}

#[test]
fn policy_step_leaves_the_encoder_bit_identical() {
    for extra in [json!({}), json!({"encoder_dropout_in_policy": true}), json!({"policy_optimizer": "adamw"})] {
        let mut m = build(&tiny(extra.clone())).unwrap();
        let data = toy_dataset(8);
        m.train_step(PHASE_AUTOENCODER, &batch(&data)).unwrap();
        let before = m.parameters();
        for _ in 0..3 {
            m.train_step(PHASE_POLICY, &batch(&data)).unwrap();
        }
        let after = m.parameters();
        let mut policy_changed = false;
        for ((n, a), (_, b)) in before.iter().zip(&after) {
            if n.starts_with("policy.") {
                policy_changed |= a != b;
            } else {
                assert!(
                    a.iter().zip(b).all(|(x, y)| x.to_bits() == y.to_bits()),
                    "{extra}: {n} changed in a policy step"
                );
            }
        }
        assert!(policy_changed, "{extra}: the policy did not train");
    }
}

#[test]
fn masked_states_do_not_reach_the_codes() {
    for mode in ["drop", "zero"] {
        for layout in ["blocks", "interleaved"] {
            let mut m = build(&tiny(json!({"masked_tokens": mode, "encoder_layout": layout}))).unwrap();
            let mut base = toy_dataset(3);
            // Mask history position 1 of every window (still valid).
            for w in 0..3 {
                bool_mut(get(&mut base, "keep"))[w * K + 1] = 0;
            }
            let z0 = predict_map(&mut m, &base);
            let mut pert = base.clone();
            for w in 0..3 {
                for e in 0..O {
                    f32_mut(get(&mut pert, "states"))[(w * K + 1) * O + e] += 5.0;
                }
            }
            let z1 = predict_map(&mut m, &pert);
            assert_eq!(output(&z0, "latents"), output(&z1, "latents"), "{mode}/{layout}: a masked state moved z");
            // A kept state does move z.
            let mut kept = base.clone();
            f32_mut(get(&mut kept, "states"))[2 * O] += 5.0;
            let z2 = predict_map(&mut m, &kept);
            assert_ne!(output(&z0, "latents"), output(&z2, "latents"));
        }
    }
}

#[test]
fn save_load_reproduces_predictions_and_resumes_training() {
    let cfg = tiny(json!({}));
    let mut m = build(&cfg).unwrap();
    let data = toy_dataset(8);
    for phase in [PHASE_AUTOENCODER, PHASE_POLICY] {
        m.train_step(phase, &batch(&data)).unwrap();
    }
    let mut bytes = vec![];
    m.save(&mut bytes).unwrap();
    let mut fresh = build(&cfg).unwrap();
    fresh.load(&mut bytes.as_slice()).unwrap();
    assert_eq!(fresh.steps(), 2);
    let (p, q) = (predict_map(&mut m, &data), predict_map(&mut fresh, &data));
    for ((n, a), (_, b)) in p.iter().zip(&q) {
        assert!(a.iter().zip(b).all(|(x, y)| x.to_bits() == y.to_bits()), "{n} differs after load");
    }
    // Optimiser state and dropout RNG came back too: the next step is identical.
    let ma = m.train_step(PHASE_POLICY, &batch(&data)).unwrap();
    let mb = fresh.train_step(PHASE_POLICY, &batch(&data)).unwrap();
    assert_eq!(ma[0].1.to_bits(), mb[0].1.to_bits());
    assert_eq!(m.parameters(), fresh.parameters());
}

#[test]
fn policy_ema_acts_with_the_average_and_trains_the_raw_weights() {
    let data = toy_dataset(8);
    let cfg = tiny(json!({"policy_ema": 0.9, "policy_lr": 3e-3, "policy_dropout": 0.0}));
    let (mut m, mut plain) =
        (build(&cfg).unwrap(), build(&tiny(json!({"policy_lr": 3e-3, "policy_dropout": 0.0}))).unwrap());
    let mut with_acts = build(&cfg).unwrap();
    for step in 0..30 {
        for x in [&mut m, &mut plain, &mut with_acts] {
            x.train_step(PHASE_POLICY, &batch(&data)).unwrap();
        }
        if step % 7 == 0 {
            predict_map(&mut with_acts, &data);
        }
    }
    // Acting in between (the averages swapped in and out) leaves training where it was, and the
    // raw weights are the plain model's: the average does not feed back into the updates.
    assert_eq!(with_acts.parameters(), m.parameters());
    assert_eq!(m.parameters(), plain.parameters());
    // The actions come from the average, not the raw weights.
    let (avg, raw) = (predict_map(&mut m, &data), predict_map(&mut plain, &data));
    assert_ne!(output(&avg, "action"), output(&raw, "action"));
    // A checkpoint written while the average is in place holds both; loaded, it acts the same
    // and resumes training from the raw weights.
    let mut bytes = vec![];
    m.save(&mut bytes).unwrap();
    let mut fresh = build(&cfg).unwrap();
    fresh.load(&mut bytes.as_slice()).unwrap();
    assert_eq!(output(&predict_map(&mut fresh, &data), "action"), output(&avg, "action"));
    for x in [&mut m, &mut fresh, &mut plain] {
        x.train_step(PHASE_POLICY, &batch(&data)).unwrap();
    }
    assert_eq!(fresh.parameters(), plain.parameters());
    assert_eq!(m.parameters(), plain.parameters());
    let bad = build(&tiny(json!({"policy_ema": 1.0}))).err().unwrap().to_string();
    assert!(bad.contains("'policy_ema' must be in (0, 1)"), "{bad}");
}

#[test]
fn broken_checkpoints_are_refused_with_the_tensor_named() {
    let cfg = tiny(json!({}));
    let m = build(&cfg).unwrap();
    let mut bytes = vec![];
    m.save(&mut bytes).unwrap();
    let mut fresh = build(&cfg).unwrap();

    let err = fresh.load(&mut &bytes[..bytes.len() - 100]).unwrap_err().to_string();
    assert!(err.contains("truncated") && err.contains("tensor '"), "{err}");
    let err = fresh.load(&mut &bytes[..5]).unwrap_err().to_string();
    assert!(err.contains("not a complete safetensors stream"), "{err}");

    // Same config, one tensor with the wrong shape.
    let (_, header) = safetensors::SafeTensors::read_metadata(&bytes).unwrap();
    let meta = header.metadata().clone();
    let mut tensors = candle_core::safetensors::load_buffer(&bytes, &Device::Cpu).unwrap();
    tensors.insert(
        "encoder.dummy".into(),
        candle_core::Tensor::zeros((K + 1, H), candle_core::DType::F32, &Device::Cpu).unwrap(),
    );
    let mut named: Vec<(String, candle_core::Tensor)> = tensors.into_iter().collect();
    named.sort_by(|a, b| a.0.cmp(&b.0));
    let bad = safetensors::serialize(named.iter().map(|(k, t)| (k.as_str(), t)), meta).unwrap();
    let err = fresh.load(&mut bad.as_slice()).unwrap_err().to_string();
    assert!(err.contains("'encoder.dummy'") && err.contains("[5, 32]") && err.contains("[4, 32]"), "{err}");

    // A different architecture is refused by its config key.
    let mut wide = build(&tiny(json!({"hidden": 64}))).unwrap();
    let err = wide.load(&mut bytes.as_slice()).unwrap_err().to_string();
    assert!(err.contains("'hidden'"), "{err}");
    // The refused loads changed nothing.
    assert_eq!(fresh.parameters(), build(&cfg).unwrap().parameters());
}

#[test]
fn parameter_counts_match_a_hand_computation_and_the_model() {
    let cfg = PcdtConfig::from_json("pcdt", &tiny(json!({}))).unwrap();
    // One block, h = 32, ff = 128: attention 4·(32·32+32) = 4224, two LNs 128,
    // MLP (32·128+128) + (128·32+32) = 8352 → 12704.
    let block = 4224 + 128 + 8352;
    // Encoder: goal 2·32+32 = 96, state 4·32+32 = 160, dummies 4·32 = 128, 2 blocks, final LN 64.
    let encoder = 96 + 160 + 128 + 2 * block + 64;
    // Decoder: mask token 32, 1 block, final LN 64, head 32·4+4 = 132.
    let decoder = 32 + block + 64 + 132;
    // Policy: state 160, action 2·32+32 = 96, embed LN 64, 2 blocks, head 32·2+2 = 66.
    let policy = 160 + 96 + 64 + 2 * block + 66;
    assert_eq!((encoder, decoder, policy), (25856, 12932, 25794));
    let counts = parameter_counts(&cfg);
    let want = vec![
        ("encoder".to_string(), encoder),
        ("decoder".into(), decoder),
        ("policy".into(), policy),
        ("total".into(), encoder + decoder + policy),
    ];
    assert_eq!(counts, want);
    let built = build(&tiny(json!({}))).unwrap().parameter_counts_by_prefix();
    for (name, n) in &counts[..3] {
        assert_eq!(built[name], *n, "{name}");
    }
    // Options change the formula consistently with the built model.
    for extra in [
        json!({"action_tokens": false, "policy_hidden": 16, "latent_projection": true, "policy_heads": 2}),
        json!({"conditioning": "goal"}),
        json!({"action_head": "gaussian_nll"}),
        json!({"action_head": "mixture", "action_components": 3}),
    ] {
        let c = PcdtConfig::from_json("pcdt", &tiny(extra.clone())).unwrap();
        let built = build(&tiny(extra.clone())).unwrap().parameter_counts_by_prefix();
        assert_eq!(parameter_counts(&c)[2].1, built["policy"], "{extra}");
    }
}

#[test]
fn config_is_checked_and_described() {
    let err = build(&tiny(json!({"hiden": 3}))).err().unwrap().to_string();
    assert!(
        err.contains("unknown field `hiden`") && err.contains("`hidden`") && err.contains("`masked_tokens`"),
        "{err}"
    );
    let err = build(&tiny(json!({"policy_hidden": 16}))).err().unwrap().to_string();
    assert!(err.contains("latent_projection"), "{err}");
    let m = build(&tiny(json!({}))).unwrap();
    let d = m.describe();
    assert_eq!(d.phases.iter().map(|p| p.name.as_str()).collect::<Vec<_>>(), vec!["autoencoder", "policy"]);
    for key in ["k", "L", "goal_dim", "hidden"] {
        assert!(d.config.get(key).is_some(), "config lacks {key}");
    }
    assert_eq!(d.config["L"], 4);
    // The described config is itself a valid config (the host may pass it back).
    build(&d.config).unwrap();
    // Goal conditioning trains only the policy; L = 0 asks for no future fields.
    let g = build(&tiny(json!({"conditioning": "goal"}))).unwrap().describe();
    assert_eq!(g.phases.len(), 1);
    let h = build(&tiny(json!({"L": 0}))).unwrap().describe();
    assert!(h.phases[0].fields.iter().all(|f| !f.name.starts_with("future")));
    // Missing or mis-shaped fields are named.
    let mut m = build(&tiny(json!({}))).unwrap();
    let mut data = toy_dataset(2);
    data.retain(|(n, _)| n != "goals");
    let err = m.train_step(PHASE_AUTOENCODER, &batch(&data)).unwrap_err().to_string();
    assert!(err.contains("'goals'"), "{err}");
    let mut data = toy_dataset(2);
    *get(&mut data, "future_states") = f32t(&[2, L + 1, O], vec![0.0; 2 * (L + 1) * O]);
    let err = m.train_step(PHASE_AUTOENCODER, &batch(&data)).unwrap_err().to_string();
    assert!(err.contains("'future_states'"), "{err}");
}

#[test]
fn released_code_options_train() {
    let data = toy_dataset(8);
    for extra in [
        json!({"L": 0}),
        json!({"masked_tokens": "zero", "encoder_layout": "interleaved", "action_tokens": false, "policy_loss": "last"}),
        json!({"conditioning": "goal"}),
        json!({"latent_encoding": "causal", "policy_optimizer": "adamw", "L": 6}),
    ] {
        let mut c = tiny(extra.clone());
        for (k, v) in [("ae_lr", 3e-3), ("policy_lr", 3e-3), ("ae_dropout", 0.0), ("policy_dropout", 0.0)] {
            c[k] = json!(v);
        }
        let mut m = build(&c).unwrap();
        let phases: Vec<String> = m.describe().phases.iter().map(|p| p.name.clone()).collect();
        let mut data = data.clone();
        if extra["L"] == 6 {
            *get(&mut data, "future_states") = f32t(&[8, 6, O], vec![0.1; 8 * 6 * O]);
            *get(&mut data, "future_valid") = boolt(&[8, 6], vec![1; 48]);
        }
        // Each phase learns under the option: its loss falls over a few steps.
        for p in &phases {
            let loss = |m: &mut CandleModel<augur_model_pcdt::Pcdt>| m.train_step(p, &batch(&data)).unwrap()[0].1;
            let first = loss(&mut m);
            let mut last = first;
            for _ in 0..30 {
                last = loss(&mut m);
            }
            assert!(last.is_finite() && last < first, "{extra}: {p} loss {first} -> {last}");
        }
        // Acting is deterministic and depends on the state.
        let (mut a, mut b) = (vec![0.0; 8 * A], vec![0.0; 8 * A]);
        m.act(&batch(&data), &mut a).unwrap();
        m.act(&batch(&data), &mut b).unwrap();
        assert_eq!(a, b, "{extra}");
        let mut moved = data.clone();
        for x in f32_mut(get(&mut moved, "states")).iter_mut() {
            *x += 0.5;
        }
        m.act(&batch(&moved), &mut b).unwrap();
        assert_ne!(a, b, "{extra}: the action ignores the states");
    }
}

/// The Gaussian-NLL head: its loss is the full NLL (at initialisation, σ = 1, it is
/// ½·act·MSE + (act/2)·log 2π), training lowers both the NLL and the action error, and the
/// learned σ shrinks on this deterministic data; acting returns the mean.
#[test]
fn gaussian_nll_head_trains_its_mean_and_variance() {
    let mut m = build(&tiny(json!({"action_head": "gaussian_nll", "policy_lr": 3e-3, "policy_dropout": 0.0}))).unwrap();
    let data = toy_dataset(64);
    let b = batch(&data);
    let metric =
        |ms: &[(String, f64)], n: &str| ms.iter().find(|(k, _)| k == n).unwrap_or_else(|| panic!("{n}: {ms:?}")).1;
    let first = m.train_step(PHASE_POLICY, &b).unwrap();
    let (nll0, mse0) = (metric(&first, "loss"), metric(&first, "action_mse"));
    let want = 0.5 * A as f64 * mse0 + 0.5 * A as f64 * (2.0 * std::f64::consts::PI).ln();
    assert!((nll0 - want).abs() < 1e-4 * want.abs().max(1.0), "NLL {nll0} vs ½·act·MSE + const {want}");
    assert_eq!(metric(&first, "log_std_mean"), 0.0);
    let mut last = first;
    for _ in 0..400 {
        last = m.train_step(PHASE_POLICY, &b).unwrap();
    }
    assert!(metric(&last, "action_mse") < 0.2 * mse0, "{last:?}");
    assert!(metric(&last, "log_std_mean") < -0.3, "σ did not shrink: {last:?}");
    assert!(metric(&last, "loss") < nll0 - 1.0, "{last:?}");
    // The description is unchanged apart from the config; act is deterministic (the mean).
    let ctx = rollout_context(&(0..8).map(|t| state(3, t)).collect::<Vec<_>>(), 5);
    assert_eq!(output(&predict_map(&mut m, &ctx), "action"), output(&predict_map(&mut m, &ctx), "action"));
}

/// Data in which every window continues in one of two ways (the same states and goal, the
/// actions +m or −m): the tanh/MSE head learns their average, near 0, while the mixture head
/// learns both: its mode is one of them, and its draws pick each about half the time.
#[test]
fn mixture_head_keeps_both_modes_where_mse_averages_them() {
    let n = 64;
    let mut data = toy_dataset(n);
    let mode = [0.7f32, -0.5];
    let (mut s, mut a) = (vec![], vec![]);
    for w in 0..n {
        let sign = if w < n / 2 { 1.0 } else { -1.0 };
        for t in 0..K {
            s.extend(state(w % (n / 2), t));
            a.extend(mode.map(|m| sign * m));
        }
    }
    *get(&mut data, "states") = f32t(&[n, K, O], s);
    *get(&mut data, "actions") = f32t(&[n, K, A], a);
    *get(&mut data, "goals") = f32t(&[n, G], vec![0.3; n * G]);
    // No action tokens: earlier actions would tell the two modes apart.
    let act_with = |extra: Value| {
        let mut c = json!({"action_tokens": false, "policy_lr": 3e-3, "policy_dropout": 0.0});
        for (key, v) in extra.as_object().unwrap() {
            c[key] = v.clone();
        }
        let mut m = build(&tiny(c)).unwrap();
        let first = m.train_step(PHASE_POLICY, &batch(&data)).unwrap()[0].1;
        let mut last = first;
        for _ in 0..300 {
            last = m.train_step(PHASE_POLICY, &batch(&data)).unwrap()[0].1;
        }
        assert!(last < first, "{extra}: loss {first} -> {last}");
        let mut out = vec![0.0; n * A];
        m.act(&batch(&data), &mut out).unwrap();
        out.chunks(A).map(|a| a.to_vec()).collect::<Vec<_>>()
    };
    // Which mode (+1 / −1) an action is within 0.15 of, if any.
    let mode_of = |a: &[f32]| {
        [1.0f32, -1.0].into_iter().find(|sign| a.iter().zip(mode).all(|(x, m)| (x - sign * m).abs() < 0.15))
    };
    for (w, avg) in act_with(json!({"action_head": "tanh_mse"})).iter().enumerate() {
        assert!(avg.iter().all(|x| x.abs() < 0.25), "window {w}: the MSE head should average the modes, got {avg:?}");
    }
    for (w, pick) in act_with(json!({"action_head": "mixture", "mixture_act": "mode"})).iter().enumerate() {
        assert!(mode_of(pick).is_some(), "window {w}: the mixture's mode {pick:?} is not one of the data's modes");
    }
    // Sampling draws between the modes (and rarely a component the data left with little weight).
    let sampled: Vec<Option<f32>> = act_with(json!({"action_head": "mixture"})).iter().map(|a| mode_of(a)).collect();
    let count = |s: f32| sampled.iter().filter(|m| **m == Some(s)).count();
    assert!(count(1.0) >= 10 && count(-1.0) >= 10 && count(1.0) + count(-1.0) >= n * 9 / 10, "{sampled:?}");
}

/// The mixture head's draws are a function of the context: acting twice, or on the rows one
/// at a time instead of as a batch, gives the same actions; yet they are draws, not the mode.
#[test]
fn mixture_draws_depend_on_the_context_alone() {
    let data = toy_dataset(32);
    let act = |extra: Value, items: &[(String, Tensor)], n: usize| {
        let mut m = build(&tiny(extra)).unwrap();
        let mut out = vec![0.0; n * A];
        m.act(&batch(items), &mut out).unwrap();
        out
    };
    let sample = json!({"action_head": "mixture", "action_components": 8});
    let all = act(sample.clone(), &data, 32);
    assert_eq!(all, act(sample.clone(), &data, 32));
    for w in [0, 7, 31] {
        let row: Vec<(String, Tensor)> = data
            .iter()
            .map(|(name, t)| {
                let per = t.shape.iter().skip(1).product::<i64>() as usize;
                let shape: Vec<usize> = std::iter::once(1).chain(t.shape.iter().skip(1).map(|&d| d as usize)).collect();
                let v = match &t.data {
                    TensorData::F32(v) => {
                        Tensor { shape: t.shape.clone(), data: TensorData::F32(v[w * per..(w + 1) * per].to_vec()) }
                    }
                    TensorData::Bool(v) => {
                        Tensor { shape: t.shape.clone(), data: TensorData::Bool(v[w * per..(w + 1) * per].to_vec()) }
                    }
                    other => panic!("{name}: {other:?}"),
                };
                (name.clone(), Tensor { shape: shape.iter().map(|&d| d as i64).collect(), ..v })
            })
            .collect();
        // The same component (a batch of one rounds its matmuls differently, by ~1e-7).
        let alone = act(sample.clone(), &row, 1);
        let close = alone.iter().zip(&all[w * A..(w + 1) * A]).all(|(x, y)| (x - y).abs() < 1e-5);
        assert!(close, "window {w} alone: {alone:?} vs {:?} in the batch", &all[w * A..(w + 1) * A]);
    }
    let mode = act(json!({"action_head": "mixture", "action_components": 8, "mixture_act": "mode"}), &data, 32);
    let differ = all.chunks(A).zip(mode.chunks(A)).filter(|(s, m)| s != m).count();
    assert!(differ > 4, "only {differ} of 32 draws differ from the most probable component");
}

/// The mixture head's component count is checked and only read by that head.
#[test]
fn mixture_components_are_checked() {
    let err = |extra: Value| build(&tiny(extra)).err().expect("config accepted").to_string();
    assert!(
        err(json!({"action_head": "mixture", "action_components": 0})).contains("'action_components' must be positive")
    );
    let e = err(json!({"action_components": 3}));
    assert!(e.contains("'action_components'") && e.contains("tanh_mse"), "{e}");
    let e = err(json!({"action_head": "gaussian_nll", "mixture_act": "mode"}));
    assert!(e.contains("'mixture_act'") && e.contains("gaussian_nll"), "{e}");
    let m = build(&tiny(json!({"action_head": "mixture"}))).unwrap();
    assert_eq!(m.describe().config["action_components"], 5);
    assert_eq!(m.describe().config["mixture_act"], "sample");
}

/// The learned timestep embedding: `timesteps` joins the policy's batch and context fields,
/// the action depends on it (and not at all with the paper's sinusoidal encoding, which never
/// reads it).
#[test]
fn learned_timestep_embedding_reads_episode_time() {
    let with_t = |ctx: &[(String, Tensor)], t0: i64| {
        let mut c = ctx.to_vec();
        c.push((
            "timesteps".into(),
            Tensor { shape: vec![1, K as i64], data: TensorData::I64((0..K as i64).map(|i| t0 + i).collect()) },
        ));
        c
    };
    let traj: Vec<[f32; O]> = (0..8).map(|t| state(3, t)).collect();
    let ctx = rollout_context(&traj, 5);
    let mut learned = build(&tiny(json!({"timestep_embedding": "learned", "max_timestep": 50}))).unwrap();
    let d = learned.describe();
    assert!(d.context.iter().any(|f| f.name == "timesteps"));
    assert!(d.phases.iter().find(|p| p.name == PHASE_POLICY).unwrap().fields.iter().any(|f| f.name == "timesteps"));
    let early = predict_map(&mut learned, &with_t(&ctx, 2));
    let late = predict_map(&mut learned, &with_t(&ctx, 30));
    assert_ne!(output(&early, "action"), output(&late, "action"));
    // Beyond the table, the last row is used (no error).
    let far = predict_map(&mut learned, &with_t(&ctx, 5000));
    assert_eq!(output(&far, "action"), output(&predict_map(&mut learned, &with_t(&ctx, 49)), "action"));

    let mut paper = build(&tiny(json!({}))).unwrap();
    assert!(!paper.describe().context.iter().any(|f| f.name == "timesteps"));
    assert_eq!(
        output(&predict_map(&mut paper, &with_t(&ctx, 2)), "action"),
        output(&predict_map(&mut paper, &with_t(&ctx, 30)), "action")
    );
}

#[test]
fn ae_loss_dims_restrict_the_autoencoder_loss_to_those_dims() {
    // Targets changed only outside the chosen dims leave the loss unchanged; with the full
    // loss (the paper's) they change it.
    let first_loss = |extra: Value, shift_dims: &[usize]| {
        let mut m = build(&tiny(extra)).unwrap();
        let mut data = toy_dataset(8);
        for (i, v) in f32_mut(get(&mut data, "future_states")).iter_mut().enumerate() {
            if shift_dims.contains(&(i % O)) {
                *v += 5.0;
            }
        }
        let metrics = m.train_step(PHASE_AUTOENCODER, &batch(&data)).unwrap();
        metrics.iter().find(|(n, _)| n == "loss").unwrap().1
    };
    let xy = json!({"ae_loss_dims": [0, 1], "ae_dropout": 0.0});
    assert_eq!(first_loss(xy.clone(), &[]), first_loss(xy.clone(), &[2, 3]));
    assert_ne!(first_loss(xy.clone(), &[]), first_loss(xy, &[1]));
    let all = json!({"ae_dropout": 0.0});
    assert!(first_loss(all.clone(), &[2, 3]) > first_loss(all, &[]) + 1.0);
    // It still learns the dims it covers.
    overfit(PHASE_AUTOENCODER, tiny(json!({"ae_lr": 3e-3, "ae_dropout": 0.0, "ae_loss_dims": [0, 3]})), 3000);
    // Bad lists are named.
    let err = build(&tiny(json!({"ae_loss_dims": [1, 1]}))).err().unwrap().to_string();
    assert!(err.contains("'ae_loss_dims' names dim 1 twice"), "{err}");
    let err = build(&tiny(json!({"ae_loss_dims": []}))).err().unwrap().to_string();
    assert!(err.contains("at least one"), "{err}");
    let mut m = build(&tiny(json!({"ae_loss_dims": [0, 9]}))).unwrap();
    let err = m.train_step(PHASE_AUTOENCODER, &batch(&toy_dataset(2))).unwrap_err().to_string();
    assert!(err.contains("'ae_loss_dims' has 9, but states have 4 dims"), "{err}");
}
