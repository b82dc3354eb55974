use mujoco_rs::prelude::*;
use mujoco_rs::wrappers::mj_editing::SpecObject;
fn main() {
    let path = "/work/main/plugins/vendor/assets/metaworld/sawyer_xyz/sawyer_reach_v3.xml";
    let mut spec = MjSpec::from_xml(path).unwrap();
    unsafe { spec.body_mut("obj").unwrap().delete() }.unwrap();
    let mut m = spec.compile().unwrap();
    {
        let f = m.ffi();
        println!("nq {} nv {} nu {} nmocap {} neq {} nbody {} ts {}", f.nq, f.nv, f.nu, f.nmocap, f.neq, f.nbody, f.opt.timestep);
    }
    println!("eq_data {:?}", m.eq_data());
    unsafe { m.eq_data_mut()[0] = [0.,0.,0., 0.,0.,0., 1.,0.,0.,0., 1.]; }
    let m = std::sync::Arc::new(m);
    let mut d = MjData::try_new(m.clone()).unwrap();
    let rs = m.name_to_id(MjtObjBase::mjOBJ_SITE, "rightEndEffector").unwrap();
    let ls = m.name_to_id(MjtObjBase::mjOBJ_SITE, "leftEndEffector").unwrap();
    let hand = m.name_to_id(MjtObjBase::mjOBJ_BODY, "hand").unwrap();
    d.forward();
    println!("qpos0 hand {:?}", d.xpos()[hand]);
    d.mocap_pos_mut()[0] = [0.0, 0.6, 0.2];
    d.mocap_quat_mut()[0] = [1.0, 0.0, 1.0, 0.0];
    d.ctrl_mut()[0] = -1.0; d.ctrl_mut()[1] = 1.0;
    let t0 = std::time::Instant::now();
    for i in 0..2000 {
        d.step();
        if i % 100 == 99 {
            let tcp: Vec<f64> = (0..3).map(|k| 0.5*(d.site_xpos()[rs][k]+d.site_xpos()[ls][k])).collect();
            let vmax = d.qvel().iter().fold(0.0f64, |a, v| a.max(v.abs()));
            println!("{i} hand {:?} tcp {:?} vmax {vmax:.2e}", d.xpos()[hand], tcp);
        }
    }
    println!("2000 steps in {:?}", t0.elapsed());
    println!("qpos {:?}", d.qpos());
    println!("quat {:?}", d.xquat()[hand]);
}
