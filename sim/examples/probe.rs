use aurl_gym::*;
use aurl_sim::controller::*;
use aurl_sim::*;
use mujoco_rs::prelude::*;
static START: std::sync::OnceLock<std::time::Instant> = std::sync::OnceLock::new();
extern "C" fn now() -> f64 { START.get_or_init(std::time::Instant::now).elapsed().as_secs_f64() }
fn main() {
    if std::env::var("TIMERS").is_ok() { unsafe { mujoco_rs::mujoco_c::mjcb_time = Some(now); } }
    let args: Vec<String> = std::env::args().collect();
    let task: TaskId = args[1].parse().unwrap();
    let action: Vec<f64> = args[2].split(',').map(|x| x.parse().unwrap()).collect();
    let bodies: Vec<&str> = args[3].split(',').collect();
    let spec = task.spec();
    let mut model = scene::build(&spec, &Assets::Dir(concat!(env!("CARGO_MANIFEST_DIR"), "/../assets/ur10_urdf").into()), &Physics::default()).unwrap();
    if let Ok(v) = std::env::var("SOLVER") { model.opt_mut().solver = v.parse().unwrap(); }
    if let Ok(v) = std::env::var("ITER") { model.opt_mut().iterations = v.parse().unwrap(); }
    if let Ok(v) = std::env::var("CONE") { model.opt_mut().cone = v.parse().unwrap(); }
    bench_steps(&model);
    { let mut sp = scene::assemble(&spec, &Assets::Dir(concat!(env!("CARGO_MANIFEST_DIR"), "/../assets/ur10_urdf").into()), &Physics::default()).unwrap(); sp.compile().unwrap(); std::fs::write(format!("/tmp/scene_{}.xml", spec.name), sp.save_xml_string(1<<20).unwrap()).unwrap(); }
    let mut data = MjData::new(&model);
    println!("nq {} nv {} ngeom {} nbody {}", model.nq(), model.nv(), model.ngeom(), model.nbody());
    let ids: Vec<usize> = bodies.iter().map(|b| model.name_to_id(MjtObjBase::mjOBJ_BODY, b).expect(b)).collect();
    for j in 0..6 { data.qpos_mut()[j] = spec.home[j]; }
    data.forward();
    let traj = trajectory(&spec, &action).unwrap();
    let mut c = UrController::new(UR10_CB3, spec.home);
    for j in 0..6 { data.ctrl_mut()[2*j] = spec.home[j]; }
    for _ in 0..150 { data.step(); }
    c.load(program(&traj));
    let mut seg = Segment{q0: spec.home, qd0:[0.0;6], qdd:[0.0;6]};
    let mut ts = 0.0;
    let t0 = std::time::Instant::now();
    let mut maxerr = [0.0f64;6]; let mut ncon=0;
    for step in 0..2000 {
        let t = step as f64 * 0.002;
        if step % 4 == 0 { let (s, _) = c.tick(); seg = s; ts = t;
           if step % 20 == 0 { let xs: Vec<String> = ids.iter().map(|&i| format!("{:.3?}", data.xpos()[i])).collect(); println!("t {t:.3} {}", xs.join(" ")); } }
        let (q, qd) = seg.at(t - ts);
        for j in 0..6 { data.ctrl_mut()[2*j] = q[j]; data.ctrl_mut()[2*j+1] = qd[j]; maxerr[j] = maxerr[j].max((data.qpos()[j]-q[j]).abs()); }
        data.step();
        ncon += data.ncon();
    }
    let tm = data.timer(); let n = tm[0].number as f64; let names=["step","fwd","inv","pos","vel","act","constraint","advance","kin","inertia","collision","make","project","broad","narrow"]; let parts: Vec<String> = (0..15).map(|i| format!("{}={:.1}", names[i], tm[i].duration/n*1e6)).collect(); println!("us/step: {}", parts.join(" "));
    println!("elapsed {:?} max tracking err {maxerr:.4?} mean ncon {:.2} warnings {:?}", t0.elapsed(), ncon as f64/2000.0, data.warning().iter().map(|w| w.number).collect::<Vec<_>>());
}
#[allow(dead_code)]
fn bench_steps(model: &MjModel) {
    let mut data = MjData::new(model);
    let t0 = std::time::Instant::now();
    for _ in 0..2000 { data.step(); }
    println!("bare 2000 steps {:?}", t0.elapsed());
    let t0 = std::time::Instant::now();
    for _ in 0..2000 { for j in 0..12 { data.ctrl_mut()[j] = 0.0; } let _ = data.qpos()[0]; }
    println!("2000x accessor {:?}", t0.elapsed());
}
