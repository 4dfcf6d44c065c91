#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use crate::vehicle::urdf::ASSUMED_THRUST_TO_WEIGHT;
use nalgebra::{Vector3, Vector4};

use super::*;

#[test]
fn paper_vehicle_is_valid_and_hovers_at_quarter_weight() {
    let v = VehicleParams::paper();
    let d = v.derived().unwrap();
    let w = 0.56 * GRAVITY;
    for f in d.hover_thrust_per_motor {
        assert!((f - w / 4.0).abs() < 1e-12);
    }
    assert!((d.thrust_to_weight - 40.0 / w).abs() < 1e-12);
    assert!(d.max_level_tilt.unwrap() > 1.0);
}

#[test]
fn plus_mixer_matches_the_paper() {
    let v = VehicleParams::paper();
    let mixer = v.validate().unwrap();
    let f = Vector4::new(1.0, 2.0, 3.5, 4.25);
    let u = mixer.controls_from_forces(&f);
    let k = v.kappa;
    assert!((u[0] - (f[0] + f[1] + f[2] + f[3])).abs() < 1e-12);
    assert!((u[1] - (f[3] - f[1])).abs() < 1e-12, "u2 = F4 − F2");
    assert!((u[2] - (f[2] - f[0])).abs() < 1e-12, "u3 = F3 − F1");
    assert!(
        (u[3] - k * (f[0] - f[1] + f[2] - f[3])).abs() < 1e-12,
        "u4 = κ(F1 − F2 + F3 − F4)"
    );
    let back = mixer.forces_from_controls(&u);
    assert!((back - f).norm() < 1e-12);
}

#[test]
fn positive_u2_rolls_positive() {
    // Rotor 4 (+y) pushing harder than rotor 2 (−y) must give a positive roll torque τx = Σ yF.
    let v = VehicleParams::paper();
    let mixer = v.validate().unwrap();
    let f = mixer.forces_from_controls(&Vector4::new(5.0, 1.0, 0.0, 0.0));
    let tau_x: f64 = v
        .rotors
        .iter()
        .zip(f.iter())
        .map(|(r, fi)| r.position.y * fi)
        .sum();
    assert!(tau_x > 0.0);
    let tau_y: f64 = v
        .rotors
        .iter()
        .zip(f.iter())
        .map(|(r, fi)| -r.position.x * fi)
        .sum();
    assert!(tau_y.abs() < 1e-12);
}

#[test]
fn invalid_parameters_are_rejected() {
    let bad = |f: fn(&mut VehicleParams)| {
        let mut v = VehicleParams::paper();
        f(&mut v);
        v.validate().unwrap_err()
    };
    assert!(matches!(
        bad(|v| v.mass = 0.0),
        VehicleError::Invalid {
            parameter: "mass",
            ..
        }
    ));
    assert!(matches!(
        bad(|v| v.mass = f64::NAN),
        VehicleError::Invalid {
            parameter: "mass",
            ..
        }
    ));
    assert!(matches!(
        bad(|v| v.inertia[(2, 2)] = -1.0),
        VehicleError::Invalid {
            parameter: "inertia",
            ..
        }
    ));
    // Iz > Ix + Iy is impossible for a rigid body.
    assert!(matches!(
        bad(|v| v.inertia[(2, 2)] = 0.05),
        VehicleError::Invalid {
            parameter: "inertia",
            ..
        }
    ));
    assert!(matches!(
        bad(|v| v.inertia[(0, 1)] = 0.001),
        VehicleError::Invalid {
            parameter: "inertia",
            ..
        }
    ));
    assert!(matches!(
        bad(|v| v.f_max = -1.0),
        VehicleError::Invalid {
            parameter: "f_max",
            ..
        }
    ));
    assert!(matches!(
        bad(|v| v.kappa = 0.0),
        VehicleError::Invalid {
            parameter: "kappa",
            ..
        }
    ));
    assert!(matches!(
        bad(|v| v.arm_length = 0.0),
        VehicleError::Invalid {
            parameter: "arm_length",
            ..
        }
    ));
    assert!(matches!(
        bad(|v| v.drag_linear.x = -0.1),
        VehicleError::Invalid {
            parameter: "drag_linear",
            ..
        }
    ));
    assert!(matches!(
        bad(|v| v.motor_time_constant = f64::INFINITY),
        VehicleError::Invalid { .. }
    ));
    // Every rotor spinning the same way: no yaw authority.
    assert!(matches!(
        bad(|v| v.rotors.iter_mut().for_each(|r| r.spin = 1.0)),
        VehicleError::Invalid {
            parameter: "rotors",
            ..
        }
    ));
    assert!(matches!(
        bad(|v| v.rotors[1].spin = 0.5),
        VehicleError::Invalid {
            parameter: "rotors",
            ..
        }
    ));
    // All rotors on the x axis: no roll authority.
    assert!(matches!(
        bad(|v| {
            for (k, r) in v.rotors.iter_mut().enumerate() {
                r.position = Vector3::new(k as f64 * 0.1 - 0.15, 0.0, 0.0);
            }
        }),
        VehicleError::Invalid {
            parameter: "rotors",
            ..
        }
    ));
}

#[test]
fn presets_by_name() {
    assert_eq!(
        VehicleParams::preset("Paper").unwrap(),
        VehicleParams::paper()
    );
    assert!(
        VehicleParams::preset("crazyflie")
            .unwrap()
            .validate()
            .is_ok()
    );
    match VehicleParams::preset("nope") {
        Err(VehicleError::UnknownPreset { known, .. }) => assert!(known.contains("paper")),
        other => panic!("{other:?}"),
    }
}

const X_URDF: &str = r#"<?xml version="1.0"?>
<robot name="tilted">
  <link name="body">
    <inertial><origin xyz="0 0 0" rpy="0 0 0"/><mass value="1.0"/>
      <inertia ixx="0.01" ixy="0" ixz="0" iyy="0.02" iyz="0" izz="0.025"/></inertial>
  </link>
  <link name="rotor_a"><inertial><mass value="0.1"/><inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/></inertial></link>
  <link name="rotor_b"><inertial><mass value="0.1"/><inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/></inertial></link>
  <link name="rotor_c"><inertial><mass value="0.1"/><inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/></inertial></link>
  <link name="rotor_d"><inertial><mass value="0.1"/><inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/></inertial></link>
  <joint name="ja" type="fixed"><parent link="body"/><child link="rotor_a"/><origin xyz="0.2 0 0" rpy="0 0 0"/></joint>
  <joint name="jb" type="continuous"><parent link="body"/><child link="rotor_b"/><origin xyz="0 0.2 0" rpy="0 0 0"/><axis xyz="0 0 1"/></joint>
  <joint name="jc" type="fixed"><parent link="body"/><child link="rotor_c"/><origin xyz="-0.2 0 0" rpy="0 0 0"/></joint>
  <joint name="jd" type="fixed"><parent link="body"/><child link="rotor_d"/><origin xyz="0 -0.2 0" rpy="0 0 0"/></joint>
</robot>"#;

#[test]
fn urdf_composite_mass_properties_use_parallel_axes() {
    let (v, notes) = load_urdf_str(
        X_URDF,
        std::path::Path::new("x.urdf"),
        &VehicleToml::default(),
    )
    .unwrap();
    assert!((v.mass - 1.4).abs() < 1e-12);
    // Four 0.1 kg point masses at 0.2 m: each axis in the plane gains 2·0.1·0.04 about x and y,
    // and 4·0.1·0.04 about z.
    assert!((v.inertia[(0, 0)] - (0.01 + 0.008)).abs() < 1e-12);
    assert!((v.inertia[(1, 1)] - (0.02 + 0.008)).abs() < 1e-12);
    assert!((v.inertia[(2, 2)] - (0.025 + 0.016)).abs() < 1e-12);
    assert!((v.arm_length - 0.2).abs() < 1e-12);
    assert_eq!(v.rotors.map(|r| r.spin), [1.0, -1.0, 1.0, -1.0]);
    assert!(notes.iter().any(|n| n.contains("F_max")));
    assert!(notes.iter().any(|n| n.contains("spin")));
}

#[test]
fn urdf_problems_are_reported() {
    let p = std::path::Path::new("x.urdf");
    let none = VehicleToml::default();
    assert!(matches!(
        load_urdf_str("<robot", p, &none),
        Err(VehicleError::Urdf { .. })
    ));
    let massless = r#"<robot name="r"><link name="a"/></robot>"#;
    let e = load_urdf_str(massless, p, &none).unwrap_err();
    assert!(e.to_string().contains("mass is zero"), "{e}");
    let three = X_URDF.replace("rotor_d", "leg_d");
    let e = load_urdf_str(&three, p, &none).unwrap_err();
    assert!(e.to_string().contains("found 3 rotor links"), "{e}");
    // Naming the rotors explicitly fixes it.
    let named = VehicleToml {
        rotor_links: Some(vec![
            "rotor_a".into(),
            "rotor_b".into(),
            "rotor_c".into(),
            "leg_d".into(),
        ]),
        f_max: Some(8.0),
        ..VehicleToml::default()
    };
    let (v, _) = load_urdf_str(&three, p, &named).unwrap();
    assert_eq!(v.f_max, 8.0);
}

#[test]
fn toml_base_with_overrides_and_typos() {
    let t: VehicleToml =
        toml::from_str("base = \"paper\"\nmass = 0.7\nthrust_to_weight = 3.0\n").unwrap();
    let (v, _) = load_toml(&t, std::path::Path::new("v.toml")).unwrap();
    assert_eq!(v.mass, 0.7);
    assert!((4.0 * v.f_max / (0.7 * GRAVITY) - 3.0).abs() < 1e-12);
    assert!(
        toml::from_str::<VehicleToml>("bsae = \"paper\"").is_err(),
        "unknown keys rejected"
    );
    let t: VehicleToml = toml::from_str("mass = 1.0").unwrap();
    let e = load_toml(&t, std::path::Path::new("v.toml")).unwrap_err();
    assert!(e.to_string().contains("missing: inertia"), "{e}");
    let t: VehicleToml =
        toml::from_str("base = \"paper\"\nf_max = 1.0\nthrust_to_weight = 2.0").unwrap();
    assert!(load_toml(&t, std::path::Path::new("v.toml")).is_err());
}

#[test]
fn toml_full_description_without_base() {
    let text = r#"
        mass = 1.0
        inertia = [0.01, 0.01, 0.018]
        arm_length = 0.25
        f_max = 6.0
        kappa = 0.02
        rotors = [
          { position = [0.25, 0.0, 0.0], spin = 1 },
          { position = [0.0, -0.25, 0.0], spin = -1 },
          { position = [-0.25, 0.0, 0.0], spin = 1 },
          { position = [0.0, 0.25, 0.0], spin = -1 },
        ]
    "#;
    let t: VehicleToml = toml::from_str(text).unwrap();
    let (v, _) = load_toml(&t, std::path::Path::new("quad.toml")).unwrap();
    assert_eq!(v.name, "quad");
    assert_eq!(v.rotors, plus_layout(0.25));
}

/// X_URDF with `extra` inserted right after `<robot …>`.
fn with_properties(extra: &str) -> String {
    X_URDF.replacen(
        "<robot name=\"tilted\">",
        &format!("<robot name=\"tilted\">\n{extra}"),
        1,
    )
}

fn load_x(xml: &str) -> (VehicleParams, Vec<String>) {
    load_urdf_str(xml, std::path::Path::new("x.urdf"), &VehicleToml::default()).unwrap()
}

#[test]
fn r9_properties_element_is_read_past_a_comment_that_mentions_it() {
    // A comment naming the element used to be taken for it, so the real one was ignored and
    // thrust-to-weight 2 and κ = 0.016 were assumed silently.
    let xml = with_properties(
        "<!-- gym-pybullet-drones: <properties arm=\"9\" kf=\"1\" km=\"1\" thrust2weight=\"9\"/> -->\n\
         <properties arm=\"0.25\" kf=\"2e-10\" km=\"5e-12\" thrust2weight=\"3\"/>",
    );
    let (v, notes) = load_x(&xml);
    assert!(
        (v.f_max - 3.0 * 1.4 * 9.81 / 4.0).abs() < 1e-12,
        "{}",
        v.f_max
    );
    assert!((v.kappa - 5e-12 / 2e-10).abs() < 1e-12);
    assert!((v.arm_length - 0.25).abs() < 1e-12);
    assert!(
        !notes
            .iter()
            .any(|n| n.contains("F_max") || n.contains("kappa")),
        "{notes:?}"
    );
}

#[test]
fn r9_properties_attribute_order_quotes_and_escapes_do_not_matter() {
    for props in [
        "<properties thrust2weight='3' km='5e-12' kf='2e-10' arm='0.25'/>",
        "<properties\n   km=\"5e-12\"\n   arm = \"0.25\"  thrust2weight=\" 3 \" kf='2e-10' drag_coeff=\"1\"></properties>",
        "<properties arm=\"0.25\" kf=\"2e-10\" km=\"5e-12\" thrust2weight=\"&#51;\"/>",
    ] {
        let (v, notes) = load_x(&with_properties(props));
        assert!((v.f_max - 3.0 * 1.4 * 9.81 / 4.0).abs() < 1e-12, "{props}");
        assert!((v.kappa - 0.025).abs() < 1e-12, "{props}");
        assert!((v.arm_length - 0.25).abs() < 1e-12, "{props}");
        assert!(!notes.iter().any(|n| n.contains("properties")), "{notes:?}");
    }
}

#[test]
fn r9_properties_that_cannot_be_used_are_reported() {
    // Only in a comment: the figures are assumed, and the notes say why.
    let (v, notes) = load_x(&with_properties(
        "<!-- <properties thrust2weight=\"3\"/> -->",
    ));
    assert!((v.f_max - ASSUMED_THRUST_TO_WEIGHT * 1.4 * 9.81 / 4.0).abs() < 1e-12);
    assert!(
        notes.iter().any(|n| n.contains("no <properties> element")),
        "{notes:?}"
    );
    // Present but not a number.
    let (_, notes) = load_x(&with_properties(
        "<properties thrust2weight=\"lots\" kf=\"2e-10\" km=\"5e-12\"/>",
    ));
    assert!(
        notes
            .iter()
            .any(|n| n.contains("thrust2weight") && n.contains("lots")),
        "{notes:?}"
    );
    assert!(notes.iter().any(|n| n.contains("F_max")), "{notes:?}");
    // Nested deeper than <robot>'s children is not the gym-pybullet-drones element.
    let nested = X_URDF.replacen(
        "<link name=\"body\">",
        "<link name=\"body\"><properties thrust2weight=\"3\"/>",
        1,
    );
    let (v, notes) = load_x(&nested);
    assert!((v.f_max - ASSUMED_THRUST_TO_WEIGHT * 1.4 * 9.81 / 4.0).abs() < 1e-12);
    assert!(
        notes.iter().any(|n| n.contains("thrust2weight")),
        "{notes:?}"
    );
}

#[test]
fn r9_extreme_vehicle_figures_are_errors_not_hangs() {
    // Found by fuzzing the vehicle TOML: a subnormal arm length made the mixer infinite and
    // nalgebra's unbounded SVD never returned.
    let toml = VehicleToml {
        base: Some("paper".into()),
        arm_length: Some(1e-321),
        ..VehicleToml::default()
    };
    let e = load_toml(&toml, std::path::Path::new("v.toml")).unwrap_err();
    assert!(e.to_string().contains("arm_length"), "{e}");
    for inertia in [
        [1e-300, 1e-300, 1e-300],
        [1e300, 1e300, 1e300],
        [1e-320, 1.0, 1.0],
    ] {
        let toml = VehicleToml {
            base: Some("paper".into()),
            inertia: Some(inertia),
            ..VehicleToml::default()
        };
        // Accepted or rejected, it returns.
        let _ = load_toml(&toml, std::path::Path::new("v.toml"));
    }
}
