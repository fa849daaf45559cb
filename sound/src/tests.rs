//! The sound model's physics, on a bare plate scene with hand-made contact events.

use super::*;
use aurl_gym::{Impact, SustainedContact};
use params::{Friction, Microphone as MicParams, Sensor, Striker, Structure as StructureParams};

const FS: f64 = 44100.0;
const SAMPLES: usize = 44100;

/// A 0.45 x 0.60 m plywood board (the swatting board) fixed at the world's origin, with
/// microphones 0.28 m either side of its centre along y on its top, and a loose ball above it.
fn scene() -> SoundScene {
    const IDENTITY: [f64; 9] = [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0];
    let body = |name: &str, fixed, position| SceneBody {
        name: name.into(),
        fixed,
        position,
        rotation: IDENTITY,
    };
    let site = |name: &str, y| SceneSite {
        name: name.into(),
        body: 1,
        position: [0.0, y, 0.006],
    };
    SoundScene {
        bodies: vec![
            body("world", true, [0.0; 3]),
            body("plate", true, [0.0; 3]),
            body("ball", false, [0.0, 0.0, 0.2]),
        ],
        sites: vec![site("mic_a", 0.28), site("mic_b", -0.28)],
    }
}

/// The asset directory of this checkout (the sound tests read its files as they are).
fn assets() -> Assets {
    Assets::Dir(std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../assets/ur10_urdf"))
}

fn params() -> SoundParams {
    let mut p = SoundParams::load(&assets(), TaskId::Swatting).unwrap();
    p.task = TaskSound {
        strikes: StrikeBodies(vec!["plate".into()]),
        sensor: Default::default(),
        structures: vec![StructureParams {
            name: "board".into(),
            bodies: vec!["plate".into()],
            material: "plywood".into(),
            kind: StructureKind::Plate {
                size_m: [0.45, 0.60],
                thickness_m: 0.012,
                axes: ["x".into(), "y".into()],
                max_frequency_hz: 6000.0,
                mounting_loss_factor: 0.0,
            },
            contact_radius_m: None,
            coupling: 0.0,
        }],
        strikers: vec![Striker {
            bodies: vec!["ball".into()],
            material: "rubber".into(),
            radius_m: 0.035,
        }],
        chatter: None,
        friction: Some(Friction {
            structures: vec!["board".into()],
            roughness_slope: 0.03,
            correlation_length_m: 0.0005,
            min_slip_m_s: 0.005,
        }),
        robot: None,
        microphones: ["mic_a", "mic_b"]
            .map(|site| MicParams {
                site: site.into(),
                structure: "board".into(),
                gain_db: 0.0,
            })
            .to_vec(),
    };
    p.sensor = Sensor {
        full_scale_velocity_m_s: 1.5,
        ..p.sensor
    };
    p
}

fn model() -> SoundModel {
    SoundModel::new(&scene(), params(), FS).unwrap()
}

fn events(impacts: Vec<Impact>, sustained: Vec<SustainedContact>) -> ContactEvents {
    ContactEvents {
        bodies: vec!["world".into(), "plate".into(), "ball".into()],
        geoms: vec!["plate".into(), "ball".into()],
        timestep: 0.002,
        samples: Vec::new(),
        impacts,
        sustained,
    }
}

/// The ball striking the board at (x, y) of the board's frame.
fn strike(onset: f64, x: f64, y: f64, impulse: f64, speed: f64) -> Impact {
    Impact {
        onset,
        body1: 1,
        body2: 2,
        geom1: 0,
        geom2: 1,
        impulse,
        approach_speed: speed,
        peak_force: 0.0,
        effective_mass: 0.04,
        position: [x, y, 0.006],
        normal: [0.0, 0.0, 1.0],
        local1: [x, y, 0.006],
        local2: [0.0, 0.0, -0.035],
    }
}

fn velocity(model: &SoundModel, events: &ContactEvents) -> Vec<Vec<f32>> {
    let mut rng = ChaCha8Rng::seed_from_u64(0);
    model
        .mic_velocity(events, &JointLog::default(), SAMPLES, &mut rng)
        .unwrap()
}

/// First sample above a tenth of the channel's peak: the wave's arrival.
fn arrival(x: &[f32]) -> usize {
    let peak = x.iter().fold(0.0f32, |m, v| m.max(v.abs()));
    x.iter().position(|v| v.abs() > 0.1 * peak).unwrap()
}

fn peak(x: &[f32]) -> f32 {
    x.iter().fold(0.0f32, |m, v| m.max(v.abs()))
}

#[test]
fn a_strike_nearer_one_microphone_arrives_there_earlier_and_louder_and_the_delay_moves_monotonically()
 {
    let model = model();
    let mut previous_tdoa = i64::MAX;
    for k in 0..9 {
        // From near mic_b (y = -0.24) to near mic_a (y = +0.24).
        let y = -0.24 + 0.06 * k as f64;
        let v = velocity(
            &model,
            &events(vec![strike(0.1, 0.05, y, 0.05, 2.0)], vec![]),
        );
        let (a, b) = (arrival(&v[0]), arrival(&v[1]));
        // Positive when the wave reaches b first; it falls as the strike moves towards a.
        let tdoa = a as i64 - b as i64;
        assert!(
            tdoa < previous_tdoa,
            "y {y}: time difference {tdoa} after {previous_tdoa}"
        );
        previous_tdoa = tdoa;
        if y.abs() > 0.05 {
            let (near, far) = if y > 0.0 { (0, 1) } else { (1, 0) };
            assert!(arrival(&v[near]) < arrival(&v[far]), "y {y}");
            assert!(
                peak(&v[near]) > 1.2 * peak(&v[far]),
                "y {y}: {} vs {}",
                peak(&v[near]),
                peak(&v[far])
            );
        }
    }
}

#[test]
fn doubling_an_impulse_doubles_the_output() {
    let model = model();
    let one = velocity(
        &model,
        &events(vec![strike(0.2, 0.1, 0.05, 0.02, 1.5)], vec![]),
    );
    let two = velocity(
        &model,
        &events(vec![strike(0.2, 0.1, 0.05, 0.04, 1.5)], vec![]),
    );
    // Exact but for the modes' silence threshold, 120 dB below full scale.
    let full_scale = model.params.sensor.full_scale_velocity_m_s as f32;
    for (a, b) in one.iter().zip(&two) {
        let scale = peak(a);
        assert!(scale > 1e-3 * full_scale);
        for (x, y) in a.iter().zip(b) {
            assert!((2.0 * x - y).abs() <= 1e-5 * full_scale, "{x} {y}");
        }
        // And through the sensor's linear part.
        let (mut sa, mut sb) = (a.clone(), b.clone());
        model.sensor_chain().unwrap().apply(&mut sa);
        model.sensor_chain().unwrap().apply(&mut sb);
        assert!(sa.iter().zip(&sb).all(|(x, y)| (2.0 * x - y).abs() <= 1e-5));
    }
}

/// Power-weighted mean frequency of `x`, Hz.
fn spectral_centroid(x: &[f32]) -> f64 {
    let mut planner = realfft::RealFftPlanner::<f32>::new();
    let fft = planner.plan_fft_forward(x.len());
    let mut input = x.to_vec();
    let mut spectrum = fft.make_output_vec();
    fft.process(&mut input, &mut spectrum).unwrap();
    let (mut num, mut den) = (0.0, 0.0);
    for (k, c) in spectrum.iter().enumerate() {
        let p = f64::from(c.norm_sqr());
        num += p * k as f64 * FS / x.len() as f64;
        den += p;
    }
    num / den
}

#[test]
fn a_faster_impact_is_a_shorter_pulse_with_more_high_frequency_energy() {
    let model = model();
    let mut previous = 0.0;
    for speed in [0.3, 1.0, 3.0, 9.0] {
        let hits = model.hits(
            &events(vec![strike(0.1, 0.1, 0.1, 0.05, speed)], vec![]),
            &mut ChaCha8Rng::seed_from_u64(0),
        );
        let v = velocity(
            &model,
            &events(vec![strike(0.1, 0.1, 0.1, 0.05, speed)], vec![]),
        );
        let centroid = spectral_centroid(&v[0][4000..8096]);
        assert!(
            centroid > previous,
            "{speed} m/s: centroid {centroid} Hz after {previous}"
        );
        previous = centroid;
        // The rubber ball's pulse is milliseconds long and shrinks as v^(-1/5).
        let tau = hits[0].tau;
        assert!(tau > 2e-4 && tau < 1e-2, "{tau}");
        let expected = hits[0].tau * (speed / 0.3f64).powf(0.2);
        let slow = model.hits(
            &events(vec![strike(0.1, 0.1, 0.1, 0.05, 0.3)], vec![]),
            &mut ChaCha8Rng::seed_from_u64(0),
        )[0]
        .tau;
        assert!((expected - slow).abs() < 1e-9 * slow.max(1.0));
    }
}

/// The complex amplitude of `x` at `f` over a Hann window starting at `t0`, `len` long.
fn tone(x: &[f32], f: f64, t0: f64, len: f64) -> f64 {
    let (a, n) = ((t0 * FS) as usize, (len * FS) as usize);
    let (mut re, mut im) = (0.0, 0.0);
    for k in 0..n {
        let w = 0.5 - 0.5 * (2.0 * PI * k as f64 / n as f64).cos();
        let t = (a + k) as f64 / FS;
        re += w * f64::from(x[a + k]) * (2.0 * PI * f * t).cos();
        im -= w * f64::from(x[a + k]) * (2.0 * PI * f * t).sin();
    }
    (re * re + im * im).sqrt()
}

fn with_mounting_loss(loss: f64) -> SoundModel {
    let mut p = params();
    if let StructureKind::Plate {
        mounting_loss_factor,
        ..
    } = &mut p.task.structures[0].kind
    {
        *mounting_loss_factor = loss;
    }
    SoundModel::new(&scene(), p, FS).unwrap()
}

/// A plate's modes decay by its material's loss factor plus its mounting's.
#[test]
fn plate_modes_ring_at_the_analytic_frequencies_and_decay_by_the_loss_factor() {
    let all = [(1, 1), (1, 2), (1, 3), (1, 4)];
    modes_ring_and_decay(&with_mounting_loss(0.0), 0.0, &all);
    // Broader, the higher modes' peaks overlap their neighbours' (4.6 % apart): the two lowest.
    modes_ring_and_decay(&with_mounting_loss(0.02), 0.02, &all[..2]);
}

fn modes_ring_and_decay(model: &SoundModel, mounting: f64, orders: &[(u32, u32)]) {
    let v = velocity(
        model,
        &events(vec![strike(0.0, 0.07, 0.11, 0.05, 2.0)], vec![]),
    );
    let plywood = &model.params.materials["plywood"];
    let kappa = plate_kappa(
        plywood.youngs_modulus_pa,
        plywood.poisson,
        plywood.density_kg_m3,
        0.012,
    );
    // Both microphones sit on the board's centre line x = 0, a nodal line of every mode with an
    // even m: the odd ones.
    for &(m, n) in orders {
        let analytic = modal::plate_mode_frequency(kappa, [0.45, 0.60], m, n);
        // The spectrum's peak near the analytic frequency, searched over +-3 % (the next mode
        // here is 4.6 % away).
        let peak_at = (0..=300)
            .map(|i| analytic * (0.97 + 0.06 * f64::from(i) / 300.0))
            .max_by(|a, b| tone(&v[0], *a, 0.05, 0.9).total_cmp(&tone(&v[0], *b, 0.05, 0.9)))
            .unwrap();
        assert!(
            (peak_at / analytic - 1.0).abs() < 0.01,
            "mode ({m},{n}): peak at {peak_at} Hz, analytic {analytic} Hz"
        );
        // Amplitude decays as exp(-pi f eta t): compare two windows e^2 apart.
        let expected = PI * analytic * (plywood.loss_factor + mounting);
        let apart = 2.0 / expected;
        let (early, late) = (
            tone(&v[0], analytic, 0.03, 0.1),
            tone(&v[0], analytic, 0.03 + apart, 0.1),
        );
        let decay = (early / late).ln() / apart;
        assert!(
            (decay / expected - 1.0).abs() < 0.05,
            "mode ({m},{n}), mounting loss {mounting}: decay {decay} /s, loss factor gives {expected} /s"
        );
    }
}

#[test]
fn nothing_touching_is_the_noise_floor_and_nothing_is_nan() {
    let model = model();
    let quiet = events(vec![], vec![]);
    assert!(velocity(&model, &quiet).iter().flatten().all(|&v| v == 0.0));
    let r = model
        .render(&quiet, &JointLog::default(), SAMPLES, 5)
        .unwrap();
    assert_eq!(r.clipped, vec![0, 0]);
    for c in &r.audio.channels {
        let rms = (c.iter().map(|v| v * v).sum::<f32>() / c.len() as f32).sqrt();
        let dbfs = 20.0 * f64::from(rms).log10();
        assert!(
            (dbfs - model.params.sensor.noise_floor_dbfs).abs() < 1.5,
            "{dbfs}"
        );
    }
    let loud = model
        .render(
            &events(vec![strike(0.1, 0.0, 0.1, 0.2, 6.0)], vec![]),
            &JointLog::default(),
            SAMPLES,
            5,
        )
        .unwrap();
    assert!(loud.audio.channels.iter().flatten().all(|v| v.is_finite()));
    assert!(loud.velocity.iter().flatten().all(|v| v.is_finite()));
}

#[test]
fn clipping_happens_only_where_the_gain_forces_it() {
    let hit = events(vec![strike(0.1, 0.0, 0.1, 0.05, 2.0)], vec![]);
    let fine = model()
        .render(&hit, &JointLog::default(), SAMPLES, 1)
        .unwrap();
    assert_eq!(fine.clipped, vec![0, 0]);
    assert_eq!(fine.audio.clipped_samples(), vec![0, 0]);
    let peak_fs = peak(&fine.audio.channels[0]);
    assert!(peak_fs > 1e-3, "{peak_fs}");
    // Enough gain drives the same strike past full scale.
    let mut hot = params();
    hot.sensor.full_scale_velocity_m_s *= f64::from(peak_fs) / 3.0;
    let hot = SoundModel::new(&scene(), hot, FS).unwrap();
    let r = hot.render(&hit, &JointLog::default(), SAMPLES, 1).unwrap();
    assert!(r.clipped[0] > 0);
    assert_eq!(r.audio.clipped_samples(), r.clipped);
}

#[test]
fn the_same_seed_gives_the_same_audio_and_another_seed_other_noise() {
    let model = model();
    let hit = events(vec![strike(0.1, 0.0, 0.1, 0.05, 2.0)], vec![]);
    let a = model
        .render(&hit, &JointLog::default(), SAMPLES, 7)
        .unwrap()
        .audio;
    let b = model
        .render(&hit, &JointLog::default(), SAMPLES, 7)
        .unwrap()
        .audio;
    let c = model
        .render(&hit, &JointLog::default(), SAMPLES, 8)
        .unwrap()
        .audio;
    assert_eq!(a, b);
    assert_ne!(a, c);
}

/// The ball dragged along y over the board at `slip` m/s, pressing with `force` N.
fn drag(force: f64, slip: f64) -> SustainedContact {
    // The plate's frame is the world's in this scene.
    let track = (0..250)
        .map(|k| {
            let t = 0.1 + 0.002 * k as f64;
            (t, force, slip, [0.0, -0.1 + slip * (t - 0.1), 0.006])
        })
        .collect();
    SustainedContact {
        body1: 1,
        body2: 2,
        geom1: 0,
        geom2: 1,
        start: 0.1,
        end: 0.6,
        track,
    }
}

#[test]
fn friction_noise_follows_normal_force_in_level_and_slip_speed_in_colour() {
    let model = model();
    let rms = |x: &[f32]| (x.iter().map(|v| v * v).sum::<f32>() / x.len() as f32).sqrt();
    let light = velocity(&model, &events(vec![], vec![drag(0.4, 0.2)]));
    let heavy = velocity(&model, &events(vec![], vec![drag(0.8, 0.2)]));
    let window = 6000..20000;
    let (l, h) = (
        rms(&light[0][window.clone()]),
        rms(&heavy[0][window.clone()]),
    );
    assert!(l > 0.0);
    assert!((h / l - 2.0).abs() < 0.01, "{h} / {l}");
    let slow = spectral_centroid(
        &velocity(&model, &events(vec![], vec![drag(0.5, 0.05)]))[0][6000..14192],
    );
    let fast =
        spectral_centroid(&velocity(&model, &events(vec![], vec![drag(0.5, 0.5)]))[0][6000..14192]);
    assert!(
        fast > 1.5 * slow,
        "centroid {fast} Hz at 0.5 m/s, {slow} Hz at 0.05 m/s"
    );
    // Resting (no slip) is silent.
    let resting = velocity(&model, &events(vec![], vec![drag(0.5, 0.0)]));
    assert!(resting.iter().flatten().all(|&v| v == 0.0));
}

#[test]
fn parameter_errors_name_what_is_wrong() {
    let mut p = params();
    p.task.microphones[1].site = "mic_missing".into();
    let err = SoundModel::new(&scene(), p, FS).err().unwrap().to_string();
    assert!(err.contains("mic_missing"), "{err}");
    let mut p = params();
    p.task.structures[0].material = "unobtainium".into();
    let err = SoundModel::new(&scene(), p, FS).err().unwrap().to_string();
    assert!(err.contains("unobtainium"), "{err}");
    let bad: Result<TaskSound, _> = toml::from_str(
        "[[structure]]\nname = \"b\"\nbodies = [\"plate\"]\nmaterial = \"plywood\"\nkind = \"plate\"\nsize_m = [1.0, 1.0]\nthickness = 0.01\naxes = [\"x\", \"y\"]\nmax_frequency_hz = 100.0\n",
    );
    let err = bad.unwrap_err().to_string();
    assert!(err.contains("thickness"), "{err}");
    let mut p = params();
    if let StructureKind::Plate {
        mounting_loss_factor,
        ..
    } = &mut p.task.structures[0].kind
    {
        *mounting_loss_factor = -0.1;
    }
    let err = SoundModel::new(&scene(), p, FS).err().unwrap().to_string();
    assert!(err.contains("mounting_loss_factor"), "{err}");
}

#[test]
fn non_finite_events_are_refused_by_name() {
    let model = model();
    let mut bad = strike(0.1, 0.0, 0.1, 0.05, 2.0);
    bad.impulse = f64::NAN;
    let mut rng = ChaCha8Rng::seed_from_u64(0);
    let err = model
        .mic_velocity(
            &events(vec![strike(0.1, 0.0, 0.0, 0.05, 2.0), bad], vec![]),
            &JointLog::default(),
            SAMPLES,
            &mut rng,
        )
        .unwrap_err()
        .to_string();
    assert!(err.contains("impact 1") && err.contains("impulse"), "{err}");
    for mass in [f64::NAN, 0.0, -0.04] {
        let mut bad = strike(0.1, 0.0, 0.1, 0.05, 2.0);
        bad.effective_mass = mass;
        let err = model
            .mic_velocity(
                &events(vec![bad], vec![]),
                &JointLog::default(),
                SAMPLES,
                &mut rng,
            )
            .unwrap_err()
            .to_string();
        assert!(
            err.contains("impact 0") && err.contains("effective_mass"),
            "{err}"
        );
    }
    let mut slide = drag(0.5, 0.2);
    slide.track[3].1 = f64::INFINITY;
    let err = model
        .mic_velocity(
            &events(vec![], vec![slide]),
            &JointLog::default(),
            SAMPLES,
            &mut rng,
        )
        .unwrap_err()
        .to_string();
    assert!(err.contains("sustained contact 0"), "{err}");
}
