//! Forward and inverse kinematics of our Panda, against panda.md's check values, an
//! independent modified-DH product, and (when fetched) example-robot-data's Panda URDF.

use std::f64::consts::{FRAC_PI_2, FRAC_PI_4};
use std::path::PathBuf;

use k::nalgebra as na;
use rand::{RngExt as _, SeedableRng as _};
use rand_chacha::ChaCha8Rng;
use tandem::robot::kinematics::{
    Arm, ArmLinks, IkOptions, KinematicsError, PackageMap, Pose, RobotModel, measure_ik, pose_error,
};
use tandem::robot::panda;

type M4 = [[f64; 4]; 4];

fn mul(a: &M4, b: &M4) -> M4 {
    let mut c = [[0.0; 4]; 4];
    for i in 0..4 {
        for j in 0..4 {
            c[i][j] = (0..4).map(|k| a[i][k] * b[k][j]).sum();
        }
    }
    c
}

/// Craig's modified DH link transform, written out: RotX(alpha) TransX(a) RotZ(theta) TransZ(d).
fn mdh(a: f64, d: f64, alpha: f64, theta: f64) -> M4 {
    let (sa, ca) = alpha.sin_cos();
    let (st, ct) = theta.sin_cos();
    [
        [ct, -st, 0.0, a],
        [st * ca, ct * ca, -sa, -d * sa],
        [st * sa, ct * sa, ca, d * ca],
        [0.0, 0.0, 0.0, 1.0],
    ]
}

/// Flange and TCP from panda.md's table, typed in again here so that the test shares nothing
/// with the URDF writer.
fn direct_dh(q: &[f64]) -> (M4, M4) {
    let rows = [
        (0.0, 0.333, 0.0),
        (0.0, 0.0, -FRAC_PI_2),
        (0.0, 0.316, FRAC_PI_2),
        (0.0825, 0.0, FRAC_PI_2),
        (-0.0825, 0.384, -FRAC_PI_2),
        (0.0, 0.0, FRAC_PI_2),
        (0.088, 0.0, FRAC_PI_2),
    ];
    let mut t = mdh(0.0, 0.0, 0.0, 0.0);
    for (i, &(a, d, alpha)) in rows.iter().enumerate() {
        t = mul(&t, &mdh(a, d, alpha, q[i]));
    }
    let flange = mul(&t, &mdh(0.0, 0.107, 0.0, 0.0));
    // Hand: RotZ(-pi/4), then 0.1034 m along its z.
    let tcp = mul(&flange, &mdh(0.0, 0.1034, 0.0, -FRAC_PI_4));
    (flange, tcp)
}

fn max_diff(p: &Pose, m: &M4) -> f64 {
    let h = p.to_homogeneous();
    let mut worst: f64 = 0.0;
    for i in 0..3 {
        for j in 0..4 {
            worst = worst.max((h[(i, j)] - m[i][j]).abs());
        }
    }
    worst
}

fn assert_close(p: &Pose, xyz: [f64; 3], r: [[f64; 3]; 3], tol_p: f64, tol_r: f64) {
    let t = p.translation.vector;
    for i in 0..3 {
        assert!((t[i] - xyz[i]).abs() <= tol_p, "position {t:?} vs {xyz:?}");
    }
    let m = p.rotation.to_rotation_matrix();
    for i in 0..3 {
        for j in 0..3 {
            assert!(
                (m[(i, j)] - r[i][j]).abs() <= tol_r,
                "rotation {m} vs {r:?}"
            );
        }
    }
}

const DIAG: [[f64; 3]; 3] = [[1.0, 0.0, 0.0], [0.0, -1.0, 0.0], [0.0, 0.0, -1.0]];

#[test]
fn fk_matches_the_published_check_values() {
    let mut arm = Arm::panda();
    // q = 0 has J4 outside its range, hence the unchecked FK.
    let zero = arm.fk_unchecked(&[0.0; 7]).expect("fk");
    assert_close(&zero.flange, [0.088, 0.0, 0.926], DIAG, 1e-9, 1e-9);
    assert!(matches!(
        arm.fk(&[0.0; 7]),
        Err(KinematicsError::OutOfLimits { .. })
    ));

    let ready = arm.fk(&panda::Q_READY).expect("fk");
    let s = 0.5f64.sqrt();
    // panda.md gives these to 6 (positions) and 4 (rotation) decimals.
    assert_close(
        &ready.flange,
        [0.306891, 0.0, 0.590282],
        [[s, -s, 0.0], [-s, -s, 0.0], [0.0, 0.0, -1.0]],
        1e-6,
        1e-9,
    );
    assert_close(&ready.tcp, [0.306891, 0.0, 0.486882], DIAG, 1e-6, 1e-9);
}

#[test]
fn urdf_chain_equals_a_direct_dh_product() {
    let mut arm = Arm::panda();
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let mut qs = vec![vec![0.0; 7], panda::Q_READY.to_vec()];
    for _ in 0..100 {
        qs.push(
            arm.limits()
                .iter()
                .map(|&(lo, hi)| rng.random_range(lo..=hi))
                .collect(),
        );
    }
    for q in &qs {
        let got = arm.fk_unchecked(q).expect("fk");
        let (flange, tcp) = direct_dh(q);
        assert!(max_diff(&got.flange, &flange) <= 1e-9, "flange at {q:?}");
        assert!(max_diff(&got.tcp, &tcp) <= 1e-9, "tcp at {q:?}");
    }
}

#[test]
fn ik_round_trips_on_random_reachable_poses() {
    let mut arm = Arm::panda();
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    let stats = measure_ik(&mut arm, 200, &mut rng, &IkOptions::default());
    println!("IK: {stats:?}");
    let rate = stats.round_trips as f64 / stats.poses as f64;
    assert!(rate >= 0.95, "IK round-trip rate {rate} ({stats:?})");
    assert_eq!(
        stats.round_trips, stats.successes,
        "a success must round-trip"
    );
}

#[test]
fn ik_is_deterministic_for_a_seeded_rng() {
    let mut arm = Arm::panda();
    let target = arm
        .fk(&[0.3, 0.2, -0.4, -1.8, 0.5, 2.0, 0.1])
        .expect("fk")
        .tcp;
    let solve = |arm: &mut Arm| {
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        arm.ik(&target, None, &mut rng, &IkOptions::default())
            .expect("reachable")
            .q
    };
    let a = solve(&mut arm);
    assert_eq!(a, solve(&mut arm));
    for (v, (lo, hi)) in a.iter().zip(arm.limits()) {
        assert!((*lo..=*hi).contains(v));
    }
}

/// 1 000 poses with timing: `cargo test --release --test kinematics ik_measurement -- --ignored --nocapture`.
#[test]
#[ignore = "measurement, not a check; prints success rate and solve times"]
fn ik_measurement() {
    let mut arm = Arm::panda();
    let mut rng = ChaCha8Rng::seed_from_u64(2024);
    let stats = measure_ik(&mut arm, 1000, &mut rng, &IkOptions::default());
    println!(
        "IK over {} poses: {} solved ({:.1} %), {} round trips; median {:.3} ms, p90 {:.3} ms, max {:.3} ms; {:.2} starts per success",
        stats.poses,
        stats.successes,
        100.0 * stats.successes as f64 / stats.poses as f64,
        stats.round_trips,
        stats.median_ms,
        stats.p90_ms,
        stats.max_ms,
        stats.mean_attempts
    );
}

fn erd_dir() -> Option<PathBuf> {
    let dir = match std::env::var_os("TANDEM_ERD_DIR") {
        Some(d) => PathBuf::from(d),
        None => PathBuf::from(env!("CARGO_MANIFEST_DIR"))
            .join("target/erd/cmeel.prefix/share/example-robot-data/robots/panda_description"),
    };
    dir.join("urdf/panda.urdf").is_file().then_some(dir)
}

#[test]
fn third_party_panda_urdf_agrees_with_ours() {
    let Some(dir) = erd_dir() else {
        println!(
            "skipped: example-robot-data not fetched (run scripts/fetch-example-robot-data.sh)"
        );
        return;
    };
    // dir = .../share/example-robot-data/robots/panda_description, and the URDF names
    // package://example-robot-data/robots/..., so the package is two levels up.
    let share = dir
        .parent()
        .and_then(|p| p.parent())
        .and_then(|p| p.parent())
        .expect("share dir");
    let packages = PackageMap::new().with_search_root(share);
    let model = RobotModel::from_urdf_file(dir.join("urdf/panda.urdf"), &packages)
        .expect("loads unchanged");
    let mut meshes = 0;
    for link in &model.robot.links {
        for c in &link.collision {
            if let urdf_rs::Geometry::Mesh { filename, .. } = &c.geometry {
                assert!(std::path::Path::new(filename).is_file(), "{filename}");
                meshes += 1;
            }
        }
    }
    assert!(meshes >= 9, "collision meshes resolved: {meshes}");
    let links = ArmLinks {
        base: "panda_link0".into(),
        flange: "panda_link8".into(),
        tcp: "panda_hand_tcp".into(),
    };
    let mut theirs = Arm::new(&model, &links).expect("their arm");
    let mut ours = Arm::panda();
    assert_eq!(theirs.limits(), ours.limits());
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let mut qs = vec![vec![0.0; 7], panda::Q_READY.to_vec()];
    for _ in 0..20 {
        qs.push(
            ours.limits()
                .iter()
                .map(|&(lo, hi)| rng.random_range(lo..=hi))
                .collect(),
        );
    }
    for q in &qs {
        let (a, b) = (
            ours.fk_unchecked(q).expect("fk"),
            theirs.fk_unchecked(q).expect("fk"),
        );
        for (x, y) in [(a.flange, b.flange), (a.tcp, b.tcp)] {
            let (pe, re) = pose_error(&x, &y);
            assert!(pe <= 1e-9 && re <= 1e-9, "at {q:?}: {pe} m, {re} rad");
        }
    }
}

#[test]
fn bad_input_gives_clear_errors() {
    let none = PackageMap::new();
    let err =
        RobotModel::from_urdf_str("<robot name='x'><link name='a'>", &none).expect_err("malformed");
    assert!(matches!(err, KinematicsError::Parse(_)), "{err}");

    let model = RobotModel::panda();
    let links = ArmLinks {
        tcp: "panda_gripper_center".into(),
        ..ArmLinks::panda()
    };
    let err = Arm::new(&model, &links).expect_err("missing link");
    assert_eq!(
        err.to_string(),
        "URDF has no link named `panda_gripper_center`"
    );

    let links = ArmLinks {
        base: "panda_leftfinger".into(),
        ..ArmLinks::panda()
    };
    assert!(matches!(
        Arm::new(&model, &links),
        Err(KinematicsError::NotBelow { .. })
    ));

    let mut arm = Arm::panda();
    let mut rng = ChaCha8Rng::seed_from_u64(0);
    let nan = Pose::from_parts(
        na::Translation3::new(f64::NAN, 0.0, 0.5),
        na::UnitQuaternion::identity(),
    );
    let err = arm
        .ik(&nan, None, &mut rng, &IkOptions::default())
        .expect_err("NaN target");
    assert_eq!(err.to_string(), "IK target is not finite");

    let far = Pose::from_parts(
        na::Translation3::new(3.0, 0.0, 0.5),
        na::UnitQuaternion::identity(),
    );
    let err = arm
        .ik(
            &far,
            None,
            &mut rng,
            &IkOptions {
                attempts: 3,
                ..IkOptions::default()
            },
        )
        .expect_err("unreachable");
    assert!(
        matches!(err, KinematicsError::NotConverged { attempts: 3, .. }),
        "{err}"
    );

    assert!(matches!(
        arm.fk(&[0.0; 6]),
        Err(KinematicsError::DofMismatch {
            expected: 7,
            got: 6
        })
    ));
    assert!(matches!(
        arm.fk(&[f64::NAN; 7]),
        Err(KinematicsError::NonFinite(_))
    ));

    let unknown = "<robot name='m'><link name='a'><visual><geometry><mesh filename='package://nowhere/a.stl'/></geometry></visual></link></robot>";
    let err = RobotModel::from_urdf_str(unknown, &none).expect_err("unknown package");
    assert!(err.to_string().contains("package `nowhere`"), "{err}");

    let cycle = "<robot name='c'><link name='a'/><link name='b'/>\
        <joint name='j1' type='fixed'><parent link='a'/><child link='b'/></joint>\
        <joint name='j2' type='fixed'><parent link='b'/><child link='a'/></joint></robot>";
    assert!(matches!(
        RobotModel::from_urdf_str(cycle, &none),
        Err(KinematicsError::Tree(_))
    ));

    let mimic = "<robot name='m'><link name='a'/><link name='b'/>\
        <joint name='j' type='prismatic'><parent link='a'/><child link='b'/><axis xyz='0 0 1'/>\
        <limit lower='0' upper='1' effort='1' velocity='1'/><mimic joint='ghost'/></joint></robot>";
    assert!(matches!(
        RobotModel::from_urdf_str(mimic, &none),
        Err(KinematicsError::Tree(_))
    ));
}
