//! Behaviour tests of the five baselines on tiny configs.

use augur_model_baselines::{MODEL_IDS, create, dt, gcbc, wt};
use augur_nn::Ctx;
use augur_plugin::serde_json::{Value, json};
use augur_plugin::{Batch, Model, Tensor, TensorData};
use candle_core::{DType, Device};

const K: usize = 4;
const O: usize = 4;
const A: usize = 2;
const G: usize = 2;
const LOOK: usize = 3;

fn merge(mut base: Value, extra: &Value) -> Value {
    for (key, v) in extra.as_object().unwrap() {
        base[key] = v.clone();
    }
    base
}

/// Tiny configs per id.
fn tiny(id: &str, extra: Value) -> Value {
    let base = json!({"observation_dim": O, "action_dim": A, "goal_dim": G, "seed": 3});
    let model = match id {
        "dt-return" | "dt-goal" => {
            json!({"k": K, "hidden": 32, "layers": 2, "heads": 2, "max_timestep": 64, "warmup_steps": 5, "lr": 1e-3})
        }
        "wt" => {
            json!({"k": K, "K": LOOK, "waypoint_hidden": [64, 64], "hidden": 32, "layers": 2, "heads": 4, "head_hidden": 32, "head_mlp": [64]})
        }
        "gcbc" | "bc" => json!({"hidden": [64, 64]}),
        other => panic!("{other}"),
    };
    merge(merge(base, &model), &extra)
}

fn window_len(id: &str) -> usize {
    if id == "gcbc" || id == "bc" { 1 } else { K }
}

fn f32t(shape: &[usize], data: Vec<f32>) -> Tensor {
    assert_eq!(shape.iter().product::<usize>(), data.len());
    Tensor::f32(shape.iter().map(|&d| d as i64).collect(), data)
}

fn boolt(shape: &[usize], data: Vec<u8>) -> Tensor {
    Tensor { shape: shape.iter().map(|&d| d as i64).collect(), data: TensorData::Bool(data) }
}

fn i64t(shape: &[usize], data: Vec<i64>) -> Tensor {
    Tensor { shape: shape.iter().map(|&d| d as i64).collect(), data: TensorData::I64(data) }
}

fn batch(items: &[(String, Tensor)]) -> Batch<'_> {
    Batch { fields: items.iter().map(|(n, t)| (n.as_str(), t.view())).collect() }
}

fn state(w: usize, t: usize) -> [f32; O] {
    let phi = 2.0 * std::f32::consts::PI * w as f32 / 64.0;
    let x = phi + 0.3 * t as f32;
    [x.sin(), x.cos(), 0.5 * (2.0 * phi + 0.2 * t as f32).sin(), 0.1 * t as f32 - 0.4]
}

/// A deterministic function of the state, inside (−1, 1).
fn action(s: &[f32; O]) -> [f32; A] {
    [0.8 * (s[0] + 0.5 * s[2]).sin(), 0.6 * (s[1] * s[3] + s[2])]
}

/// `n` windows of length `k` with every field any baseline reads (all valid).
fn toy(n: usize, k: usize) -> Vec<(String, Tensor)> {
    let (mut s, mut a, mut g, mut la, mut r, mut ts) = (vec![], vec![], vec![], vec![], vec![], vec![]);
    for w in 0..n {
        for t in 0..k {
            let st = state(w, t);
            s.extend(st);
            a.extend(action(&st));
            la.extend(state(w, t + LOOK));
            r.push(1.0 - 0.1 * t as f32 + 0.01 * w as f32);
            ts.push((t + w % 5) as i64);
        }
        let phi = 2.0 * std::f32::consts::PI * w as f32 / 64.0;
        g.extend([phi.cos(), phi.sin()]);
    }
    vec![
        ("states".into(), f32t(&[n, k, O], s)),
        ("valid".into(), boolt(&[n, k], vec![1; n * k])),
        ("keep".into(), boolt(&[n, k], vec![1; n * k])),
        ("actions".into(), f32t(&[n, k, A], a)),
        ("goals".into(), f32t(&[n, G], g)),
        ("lookahead_states".into(), f32t(&[n, k, O], la)),
        ("returns_to_go".into(), f32t(&[n, k], r)),
        ("timesteps".into(), i64t(&[n, k], ts)),
    ]
}

fn metric(m: &[(String, f64)], name: &str) -> f64 {
    m.iter().find(|(n, _)| n == name).unwrap_or_else(|| panic!("no metric {name} in {m:?}")).1
}

fn acts(m: &mut dyn Model, items: &[(String, Tensor)], n: usize) -> Vec<f32> {
    let mut a = vec![0.0; n * A];
    m.act(&batch(items), &mut a).unwrap();
    a
}

/// Trains `phase` until `watch` falls below 5% of its first value.
fn overfit(id: &str, phase: &str, extra: Value, watch: &str, max_steps: usize) {
    let mut m = create(id, &tiny(id, extra)).unwrap();
    let data = toy(64, window_len(id));
    let b = batch(&data);
    let (mut first, mut last) = (None, f64::INFINITY);
    for _ in 0..max_steps {
        let metrics = m.train_step(phase, &b).unwrap();
        last = metric(&metrics, watch);
        let f = *first.get_or_insert(last);
        if last < 0.05 * f {
            return;
        }
    }
    panic!("{id}/{phase}: {watch} {last} did not fall below 5% of its initial {}", first.unwrap());
}

#[test]
fn dt_return_overfits() {
    overfit("dt-return", "policy", json!({"dropout": 0.0}), "loss", 1500);
}

#[test]
fn dt_goal_overfits() {
    overfit("dt-goal", "policy", json!({"dropout": 0.0}), "loss", 1500);
}

#[test]
fn wt_waypoint_network_overfits() {
    overfit("wt", "waypoint", json!({}), "loss", 1500);
}

#[test]
fn wt_policy_mean_action_overfits() {
    overfit("wt", "policy", json!({"dropout": 0.0}), "action_mse", 1500);
}

#[test]
fn gcbc_and_bc_mean_actions_overfit() {
    overfit("gcbc", "policy", json!({}), "action_mse", 1500);
    overfit("bc", "policy", json!({}), "action_mse", 1500);
}

#[test]
fn gaussian_models_act_with_the_mean_they_were_fitted_to() {
    // After fitting, act's deterministic action is close to the data's action.
    let mut m = create("gcbc", &tiny("gcbc", json!({"lr": 3e-3}))).unwrap();
    let data = toy(32, 1);
    for _ in 0..600 {
        m.train_step("policy", &batch(&data)).unwrap();
    }
    let a = acts(m.as_mut(), &data, 32);
    let want = match &data[3].1.data {
        TensorData::F32(v) => v.clone(),
        _ => unreachable!(),
    };
    let mse: f32 = a.iter().zip(&want).map(|(x, y)| (x - y) * (x - y)).sum::<f32>() / a.len() as f32;
    assert!(mse < 0.01, "mean-action mse {mse}");
}

fn bump(x: &candle_core::Tensor, from: usize, by: f32) -> candle_core::Tensor {
    let mut v = x.to_vec3::<f32>().unwrap();
    for row in v.iter_mut() {
        for step in row.iter_mut().skip(from) {
            for e in step.iter_mut() {
                *e += by;
            }
        }
    }
    candle_core::Tensor::new(v, &Device::Cpu).unwrap()
}

#[test]
fn dt_is_causal_bit_exactly() {
    let dev = Device::Cpu;
    for id in ["dt-return", "dt-goal"] {
        let m = dt::build(id, &tiny(id, json!({}))).unwrap();
        let cond = candle_core::Tensor::randn(0f32, 1.0, (2, K, 32), &dev).unwrap();
        let states = candle_core::Tensor::randn(0f32, 1.0, (2, K, O), &dev).unwrap();
        let actions = candle_core::Tensor::randn(0f32, 1.0, (2, K, A), &dev).unwrap();
        let ts = candle_core::Tensor::new(&[[3u32, 4, 5, 6], [0, 1, 2, 3]], &dev).unwrap();
        let valid = candle_core::Tensor::ones((2, K), DType::F32, &dev).unwrap();
        let run =
            |c: &candle_core::Tensor, s: &candle_core::Tensor, a: &candle_core::Tensor, t: &candle_core::Tensor| {
                m.net.forward_tokens(c, s, a, t, &valid, &mut Ctx::eval()).unwrap().to_vec3::<f32>().unwrap()
            };
        let base = run(&cond, &states, &actions, &ts);
        for t in 0..K - 1 {
            // Everything after s_t: a_t, and R̂/g, s, a and the timestep at later steps.
            let mut tv = ts.to_vec2::<u32>().unwrap();
            for row in tv.iter_mut() {
                for x in row.iter_mut().skip(t + 1) {
                    *x += 7;
                }
            }
            let ts2 = candle_core::Tensor::new(tv, &dev).unwrap();
            let out = run(&bump(&cond, t + 1, 1.5), &bump(&states, t + 1, -2.0), &bump(&actions, t, 0.7), &ts2);
            for r in 0..2 {
                for i in 0..=t {
                    assert_eq!(base[r][i], out[r][i], "{id}: step {i} changed when perturbing after {t}");
                }
                assert_ne!(base[r][t + 1], out[r][t + 1], "{id}: step {} should see its own inputs", t + 1);
            }
        }
        // Left padding (valid = 0) is invisible to the real positions.
        let valid = candle_core::Tensor::new(&[[0f32, 0., 1., 1.], [1., 1., 1., 1.]], &dev).unwrap();
        let run_v = |s: &candle_core::Tensor, a: &candle_core::Tensor| {
            m.net.forward_tokens(&cond, s, a, &ts, &valid, &mut Ctx::eval()).unwrap().to_vec3::<f32>().unwrap()
        };
        let p0 = run_v(&states, &actions);
        let mut sv = states.to_vec3::<f32>().unwrap();
        let mut av = actions.to_vec3::<f32>().unwrap();
        for i in 0..2 {
            sv[0][i] = vec![9.0; O];
            av[0][i] = vec![-10.0; A];
        }
        let p1 = run_v(&candle_core::Tensor::new(sv, &dev).unwrap(), &candle_core::Tensor::new(av, &dev).unwrap());
        assert_eq!(p0[0][2..], p1[0][2..], "{id}: padding leaked");
        assert_eq!(p0[1], p1[1]);
    }
}

#[test]
fn wt_policy_is_causal_bit_exactly() {
    let dev = Device::Cpu;
    let m = wt::build(&tiny("wt", json!({}))).unwrap();
    let states = candle_core::Tensor::randn(0f32, 1.0, (2, K, O), &dev).unwrap();
    let goals = candle_core::Tensor::randn(0f32, 1.0, (2, G), &dev).unwrap();
    let wps = candle_core::Tensor::randn(0f32, 1.0, (2, K, G), &dev).unwrap();
    let valid = candle_core::Tensor::ones((2, K), DType::F32, &dev).unwrap();
    let p = &m.net.policy;
    let base = p.features(&states, &goals, &wps, &valid, &mut Ctx::eval()).unwrap().to_vec3::<f32>().unwrap();
    for t in 0..K - 1 {
        let out = p
            .features(&bump(&states, t + 1, 1.5), &goals, &bump(&wps, t + 1, -1.0), &valid, &mut Ctx::eval())
            .unwrap()
            .to_vec3::<f32>()
            .unwrap();
        for r in 0..2 {
            for i in 0..=t {
                assert_eq!(base[r][i], out[r][i], "step {i} changed when perturbing after {t}");
            }
            assert_ne!(base[r][t + 1], out[r][t + 1]);
        }
    }
}

#[test]
fn wt_phases_train_disjoint_parameters() {
    let mut m = wt::build(&tiny("wt", json!({}))).unwrap();
    let data = toy(8, K);
    for (phase, own) in [("waypoint", "waypoint."), ("policy", "policy."), ("waypoint", "waypoint.")] {
        let before = m.parameters();
        for _ in 0..2 {
            m.train_step(phase, &batch(&data)).unwrap();
        }
        let after = m.parameters();
        let mut changed = false;
        for ((n, a), (_, b)) in before.iter().zip(&after) {
            if n.starts_with(own) {
                changed |= a != b;
            } else {
                assert!(a.iter().zip(b).all(|(x, y)| x.to_bits() == y.to_bits()), "{phase} step changed {n}");
            }
        }
        assert!(changed, "{phase} did not train its own parameters");
    }
    // predict returns the waypoint in goal space for each context.
    let out = m.predict(&batch(&data)).unwrap();
    let w = out.iter().find(|(n, _)| n == "waypoint").unwrap();
    assert_eq!(w.1.shape, vec![8, G as i64]);
}

#[test]
fn wt_goal_indices_select_the_waypoint_space() {
    // ŵ is residual on s[goal_indices]: with the waypoint MLP's output layer zeroed it is exactly s_t[gi].
    let m = wt::build(&tiny("wt", json!({"goal_indices": [3, 1]}))).unwrap();
    for (n, v) in m.varmap().data().lock().unwrap().iter() {
        if n.starts_with("waypoint.out.") {
            v.set(&v.as_tensor().zeros_like().unwrap()).unwrap();
        }
    }
    let data = toy(2, K);
    let mut mm = m;
    let out = mm.predict(&batch(&data)).unwrap();
    let w = out.iter().find(|(n, _)| n == "waypoint").unwrap().1.as_f32().unwrap().to_vec();
    let s = state(1, K - 1);
    assert_eq!(&w[2..4], &[s[3], s[1]]);
    let err = wt::build(&tiny("wt", json!({"goal_indices": [0, 9]}))).err().unwrap().to_string();
    assert!(err.contains("goal index 9"), "{err}");
    let err = wt::build(&tiny("wt", json!({"goal_indices": [0]}))).err().unwrap().to_string();
    assert!(err.contains("goal_indices"), "{err}");
}

#[test]
fn save_load_reproduces_actions_and_resumes_training() {
    for id in MODEL_IDS {
        let cfg = tiny(id, json!({}));
        let mut m = create(id, &cfg).unwrap();
        let data = toy(6, window_len(id));
        let phases: Vec<String> = m.describe().phases.iter().map(|p| p.name.clone()).collect();
        for p in &phases {
            m.train_step(p, &batch(&data)).unwrap();
        }
        let mut bytes = vec![];
        m.save(&mut bytes).unwrap();
        let mut fresh = create(id, &cfg).unwrap();
        assert_ne!(
            acts(m.as_mut(), &data, 6),
            acts(fresh.as_mut(), &data, 6),
            "{id}: a trained model acts like a fresh one"
        );
        fresh.load(&mut bytes.as_slice()).unwrap();
        let (a, b) = (acts(m.as_mut(), &data, 6), acts(fresh.as_mut(), &data, 6));
        assert!(a.iter().zip(&b).all(|(x, y)| x.to_bits() == y.to_bits()), "{id}: actions differ after load");
        // Optimiser state, step count (DT's warmup) and dropout RNG came back: the next step is identical.
        let last = phases.last().unwrap();
        let ma = m.train_step(last, &batch(&data)).unwrap();
        let mb = fresh.train_step(last, &batch(&data)).unwrap();
        assert_eq!(ma, mb, "{id}");
        let (a, b) = (acts(m.as_mut(), &data, 6), acts(fresh.as_mut(), &data, 6));
        assert!(a.iter().zip(&b).all(|(x, y)| x.to_bits() == y.to_bits()), "{id}: diverged after a resumed step");
        // Another architecture is refused by its config key.
        let other = match id {
            "gcbc" | "bc" => json!({"hidden": [32, 64]}),
            _ => json!({"hidden": 64}),
        };
        let err = create(id, &tiny(id, other)).unwrap().load(&mut bytes.as_slice()).unwrap_err().to_string();
        assert!(err.contains("'hidden'"), "{id}: {err}");
    }
}

#[test]
fn dt_warmup_scales_the_first_steps_linearly() {
    let data = toy(8, K);
    let step_delta = |warmup: u64| {
        let mut m =
            dt::build("dt-return", &tiny("dt-return", json!({"warmup_steps": warmup, "dropout": 0.0}))).unwrap();
        let before = m.parameters();
        let metrics = m.train_step("policy", &batch(&data)).unwrap();
        let after = m.parameters();
        let d: Vec<f32> = before
            .iter()
            .zip(&after)
            .flat_map(|((_, a), (_, b))| a.iter().zip(b).map(|(x, y)| y - x).collect::<Vec<_>>())
            .collect();
        (d, metric(&metrics, "lr"))
    };
    let (full, lr_full) = step_delta(0);
    let (quarter, lr_quarter) = step_delta(4);
    assert_eq!(lr_full, 1e-3);
    assert!((lr_quarter - 0.25e-3).abs() < 1e-12, "{lr_quarter}");
    let norm = |v: &[f32]| v.iter().map(|x| (*x as f64).powi(2)).sum::<f64>().sqrt();
    let diff: Vec<f32> = full.iter().zip(&quarter).map(|(f, q)| 0.25 * f - q).collect();
    assert!(norm(&full) > 0.0);
    assert!(norm(&diff) < 1e-3 * norm(&full), "the warmup step is not a quarter of the full step");
    // The multiplier reaches 1 after warmup_steps steps.
    let mut m = dt::build("dt-return", &tiny("dt-return", json!({"warmup_steps": 3}))).unwrap();
    let lrs: Vec<f64> = (0..5).map(|_| metric(&m.train_step("policy", &batch(&data)).unwrap(), "lr")).collect();
    let want = [1e-3 / 3.0, 2e-3 / 3.0, 1e-3, 1e-3, 1e-3];
    assert!(lrs.iter().zip(want).all(|(a, b)| (a - b).abs() < 1e-12), "{lrs:?}");
}

#[test]
fn bad_config_keys_are_rejected_naming_the_valid_ones() {
    for (id, valid_key) in [
        ("dt-return", "`warmup_steps`"),
        ("dt-goal", "`max_timestep`"),
        ("wt", "`goal_indices`"),
        ("gcbc", "`log_std_init`"),
        ("bc", "`dropout`"),
    ] {
        let err = create(id, &tiny(id, json!({"hiden": 3}))).err().unwrap().to_string();
        assert!(err.contains(id) && err.contains("unknown field `hiden`") && err.contains(valid_key), "{id}: {err}");
    }
    let err = create("dt-return", &tiny("dt-return", json!({"heads": 3}))).err().unwrap().to_string();
    assert!(err.contains("divisible"), "{err}");
    let err = create("gcbc", &tiny("gcbc", json!({"dropout": 1.0}))).err().unwrap().to_string();
    assert!(err.contains("'dropout'"), "{err}");
    assert!(create("nope", &json!({})).is_err());
}

#[test]
fn descriptions_name_their_fields_and_symbols() {
    let expect: [(&str, &[&str], &[&str]); 5] = [
        ("dt-return", &["policy"], &["states", "actions", "returns_to_go", "timesteps", "valid"]),
        ("dt-goal", &["policy"], &["states", "actions", "goals", "timesteps", "valid"]),
        ("wt", &["waypoint", "policy"], &["states", "goals", "valid"]),
        ("gcbc", &["policy"], &["states", "goals", "valid"]),
        ("bc", &["policy"], &["states", "valid"]),
    ];
    for (id, phases, context) in expect {
        let m = create(id, &tiny(id, json!({}))).unwrap();
        let d = m.describe();
        assert_eq!(d.id, id);
        assert_eq!(d.phases.iter().map(|p| p.name.as_str()).collect::<Vec<_>>(), phases, "{id}");
        assert_eq!(d.context.iter().map(|f| f.name.as_str()).collect::<Vec<_>>(), context, "{id}");
        // Every symbol in every shape resolves from the config.
        for f in d.phases.iter().flat_map(|p| p.fields.iter()).chain(&d.context).chain(&d.predictions) {
            assert!(
                augur_plugin::fields::ALL.contains(&f.name.as_str()) || d.predictions.iter().any(|p| p.name == f.name),
                "{id}: {}",
                f.name
            );
            for dim in &f.shape {
                if let augur_plugin::spec::Dim::Symbol(s) = dim {
                    assert!(
                        s == "B" || d.config.get(s).and_then(Value::as_u64).is_some(),
                        "{id}: symbol {s} of {} not in config",
                        f.name
                    );
                }
            }
        }
        // The described config is itself a valid config.
        create(id, &d.config).unwrap();
    }
    let w = create("wt", &tiny("wt", json!({}))).unwrap().describe();
    assert_eq!(w.config["K"], LOOK);
    assert_eq!(w.config["goal_indices"], json!([0, 1]));
    assert!(w.phases[0].fields.iter().any(|f| f.name == "lookahead_states"));
    assert!(w.predictions.iter().any(|f| f.name == "waypoint"));
}

#[test]
fn parameter_counts_at_defaults() {
    let cfg = |goal: usize| json!({"observation_dim": 29, "action_dim": 8, "goal_dim": goal});
    // DT: timestep table 1000·128, R̂ 1·128+128, state 29·128+128, action 8·128+128, embed_ln 256,
    // 3 blocks of 4·(128·128+128) + 512 + (128·512+512) + (512·128+128) = 198272, ln_f 256, head 1032.
    let dt_r = 128_000 + 256 + 3840 + 1152 + 256 + 3 * 198_272 + 256 + 1032;
    let dt_g = dt_r - 256 + (29 * 128 + 128);
    // WT waypoint: (31→1024) + 3·(1024→1024) + (1024→2); policy: token 33→128, pos 20·128, 2 blocks,
    // ln_f, 128→512, 512→1024, mean 1024→8, log_std 8.
    let wt_wp = 32_768 + 3 * 1_049_600 + 2050;
    let wt_pol = 4352 + 2560 + 2 * 198_272 + 256 + 66_048 + 525_312 + 8200 + 8;
    let gcbc = 32_768 + 1_049_600 + 8200 + 8;
    let bc = 30_720 + 1_049_600 + 8200 + 8;
    assert_eq!((dt_r, dt_g, wt_wp, wt_pol, gcbc, bc), (729_608, 733_192, 3_183_618, 1_003_280, 1_090_576, 1_088_528));

    let dc = dt::DtConfig::from_json("dt-return", &cfg(2)).unwrap();
    assert_eq!(dt::parameter_count(&dc, augur_model_baselines::DtConditioning::Return), dt_r);
    let built = dt::build("dt-return", &cfg(2)).unwrap().parameter_counts_by_prefix();
    assert_eq!(built["policy"], dt_r);
    let dg = dt::DtConfig::from_json("dt-goal", &cfg(29)).unwrap();
    assert_eq!(dt::parameter_count(&dg, augur_model_baselines::DtConditioning::Goal), dt_g);
    assert_eq!(dt::build("dt-goal", &cfg(29)).unwrap().parameter_counts_by_prefix()["policy"], dt_g);

    let wc = wt::WtConfig::from_json("wt", &cfg(2)).unwrap();
    assert_eq!(
        wt::parameter_counts(&wc),
        vec![("waypoint".into(), wt_wp), ("policy".into(), wt_pol), ("total".into(), wt_wp + wt_pol)]
    );
    let built = wt::build(&cfg(2)).unwrap().parameter_counts_by_prefix();
    assert_eq!((built["waypoint"], built["policy"]), (wt_wp, wt_pol));

    let gc = gcbc::GcbcConfig::from_json("gcbc", &cfg(2)).unwrap();
    assert_eq!((gcbc::parameter_count(&gc, true), gcbc::parameter_count(&gc, false)), (gcbc, bc));
    assert_eq!(gcbc::build("gcbc", &cfg(2)).unwrap().parameter_counts_by_prefix()["policy"], gcbc);
    assert_eq!(gcbc::build("bc", &cfg(2)).unwrap().parameter_counts_by_prefix()["policy"], bc);
}

#[test]
fn timesteps_beyond_the_table_are_clamped_not_refused() {
    let mut m = create("dt-return", &tiny("dt-return", json!({}))).unwrap();
    let mut data = toy(2, K);
    // The table has 64 rows: 64 and 500 use row 63, −1 uses row 0.
    data[7].1 = i64t(&[2, K], vec![63, 64, 500, -1, 0, 1, 2, 3]);
    let beyond = acts(m.as_mut(), &data, 2);
    data[7].1 = i64t(&[2, K], vec![63, 63, 63, 0, 0, 1, 2, 3]);
    let clamped = acts(m.as_mut(), &data, 2);
    assert_eq!(beyond, clamped, "out-of-table timesteps must act as the clamped ones");
    // And the embedding is read: other in-table timesteps change the action.
    data[7].1 = i64t(&[2, K], vec![10, 11, 12, 13, 20, 21, 22, 23]);
    assert_ne!(acts(m.as_mut(), &data, 2), clamped);
}

#[test]
fn wt_padding_is_seen_by_default_and_hidden_with_padding_mask() {
    let dev = Device::Cpu;
    let states = candle_core::Tensor::randn(0f32, 1.0, (1, K, O), &dev).unwrap();
    let goals = candle_core::Tensor::randn(0f32, 1.0, (1, G), &dev).unwrap();
    let wps = candle_core::Tensor::randn(0f32, 1.0, (1, K, G), &dev).unwrap();
    let valid = candle_core::Tensor::new(&[[0f32, 1., 1., 1.]], &dev).unwrap();
    let mut sv = states.to_vec3::<f32>().unwrap();
    sv[0][0] = vec![5.0; O];
    let padded = candle_core::Tensor::new(sv, &dev).unwrap();
    for (mask, hidden) in [(false, false), (true, true)] {
        let m = wt::build(&tiny("wt", json!({"padding_mask": mask}))).unwrap();
        let f = |s: &candle_core::Tensor| {
            m.net.policy.features(s, &goals, &wps, &valid, &mut Ctx::eval()).unwrap().to_vec3::<f32>().unwrap()
        };
        let (a, b) = (f(&states), f(&padded));
        assert_eq!(a[0][1..] == b[0][1..], hidden, "padding_mask {mask}");
    }
    // The waypoint loss skips padding unless the released behaviour is asked for.
    let mut data = toy(4, K);
    data[1].1 = boolt(&[4, K], [0u8, 1, 1, 1].repeat(4));
    let loss = |on_padding: bool| {
        let mut m = create("wt", &tiny("wt", json!({"waypoint_loss_on_padding": on_padding}))).unwrap();
        metric(&m.train_step("waypoint", &batch(&data)).unwrap(), "loss")
    };
    assert_ne!(loss(false), loss(true));
}

/// The host reads `state_normalization` from `describe().config`: DT_R / DT_G default to the
/// dataset mean/std (plugins/models/pcdt/METHOD.md §8), the others to raw states; both values are accepted by every id,
/// anything else is refused naming the valid values.
#[test]
fn state_normalization_defaults_per_model_and_is_configurable() {
    for (id, default) in
        [("dt-return", "mean_std"), ("dt-goal", "mean_std"), ("wt", "none"), ("gcbc", "none"), ("bc", "none")]
    {
        let d = create(id, &tiny(id, json!({}))).unwrap().describe();
        assert_eq!(d.config["state_normalization"], default, "{id}");
        let other = if default == "none" { "mean_std" } else { "none" };
        let d = create(id, &tiny(id, json!({"state_normalization": other}))).unwrap().describe();
        assert_eq!(d.config["state_normalization"], other, "{id}");
        let err = create(id, &tiny(id, json!({"state_normalization": "zscore"}))).err().unwrap().to_string();
        assert!(err.contains("zscore") && err.contains("mean_std") && err.contains("none"), "{id}: {err}");
    }
}
