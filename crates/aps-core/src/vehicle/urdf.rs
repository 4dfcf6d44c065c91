//! Loading vehicles from URDF and from a TOML sidecar.
//!
//! URDF holds mass, inertia and geometry; it cannot hold motor limits, the rotor drag ratio κ, the
//! motor time constant, drag coefficients or spin directions. Those come from a TOML file
//! ([`VehicleToml`]); what neither gives is assumed and reported back to the caller.
//!
//! From a URDF, APS takes: the total mass and composite inertia of all links (through their
//! joint origins, at zero joint angles, about the overall centre of mass); the rotors as the four
//! links whose names contain `prop`, `rotor` or `motor` (or those the TOML lists), at their
//! link origin plus `<inertial><origin>` offset; the arm length as the rotors' mean horizontal
//! distance from the centre of mass. The non-standard `<properties arm=".." kf=".." km=".."
//! thrust2weight="..">` element of gym-pybullet-drones models is read too, when present.

use std::collections::{HashMap, HashSet};
use std::path::{Path, PathBuf};

use nalgebra::{Isometry3, Matrix3, Rotation3, Translation3, UnitQuaternion, Vector3};
use serde::{Deserialize, Serialize};

use super::{Rotor, VehicleParams};
use crate::error::VehicleError;
use crate::state::GRAVITY;

/// Thrust-to-weight ratio assumed when nothing gives F_max.
pub const ASSUMED_THRUST_TO_WEIGHT: f64 = 2.0;
/// κ (m) assumed when nothing gives it.
pub const ASSUMED_KAPPA: f64 = 0.016;
/// Motor time constant (s) assumed when nothing gives it.
pub const ASSUMED_MOTOR_TAU: f64 = 0.02;

/// A rotor given explicitly in TOML.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RotorToml {
    /// Position relative to the centre of mass, body frame (m).
    pub position: [f64; 3],
    /// +1 or −1.
    pub spin: f64,
}

/// The TOML vehicle description: a starting point (`base` preset or `urdf` file, or neither when
/// every field is given) plus overrides. Unknown keys are rejected so typos do not pass silently.
///
/// ```toml
/// name = "my-cf2x"
/// urdf = "cf2x.urdf"          # relative to this file
/// thrust_to_weight = 2.25     # or f_max = 0.149
/// kappa = 0.0251
/// motor_time_constant = 0.01
/// drag_linear = [0.01, 0.01, 0.02]
/// spins = [1, -1, 1, -1]      # in rotor order
/// ```
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct VehicleToml {
    /// Name (default: the URDF robot name, or the preset's).
    pub name: Option<String>,
    /// Start from this preset.
    pub base: Option<String>,
    /// Start from this URDF file (relative paths are relative to the TOML file).
    pub urdf: Option<PathBuf>,
    /// Total mass (kg).
    pub mass: Option<f64>,
    /// Principal moments [Ix, Iy, Iz] (kg·m²).
    pub inertia: Option<[f64; 3]>,
    /// Full inertia tensor, rows (kg·m²); exclusive with `inertia`.
    pub inertia_matrix: Option<[[f64; 3]; 3]>,
    /// Arm length (m).
    pub arm_length: Option<f64>,
    /// Four rotors, replacing those of the base or URDF.
    pub rotors: Option<Vec<RotorToml>>,
    /// Names of the four URDF links that are rotors, in rotor order.
    pub rotor_links: Option<Vec<String>>,
    /// Spin signs in rotor order.
    pub spins: Option<[f64; 4]>,
    /// Largest thrust of one motor (N).
    pub f_max: Option<f64>,
    /// Alternative to `f_max`: 4·F_max / (m·g).
    pub thrust_to_weight: Option<f64>,
    /// Drag-torque-to-thrust ratio κ (m).
    pub kappa: Option<f64>,
    /// Motor time constant (s).
    pub motor_time_constant: Option<f64>,
    /// Linear drag per body axis (N·s/m).
    pub drag_linear: Option<[f64; 3]>,
    /// Quadratic drag per body axis (N·s²/m²).
    pub drag_quadratic: Option<[f64; 3]>,
}

fn urdf_err(path: &Path, message: impl Into<String>) -> VehicleError {
    VehicleError::Urdf {
        path: path.to_path_buf(),
        message: message.into(),
    }
}

fn pose_of(origin: &urdf_rs::Pose) -> Isometry3<f64> {
    let [x, y, z] = origin.xyz.0;
    let [r, p, yaw] = origin.rpy.0;
    // URDF rpy: fixed-axis roll, then pitch, then yaw: R = Rz(yaw)·Ry(pitch)·Rx(roll).
    let rot = Rotation3::from_euler_angles(r, p, yaw);
    Isometry3::from_parts(
        Translation3::new(x, y, z),
        UnitQuaternion::from_rotation_matrix(&rot),
    )
}

/// The figures APS reads from a gym-pybullet-drones `<properties .../>` element.
const PROPERTY_NAMES: [&str; 4] = ["arm", "kf", "km", "thrust2weight"];

/// Attributes of the gym-pybullet-drones `<properties .../>` element (a direct child of
/// `<robot>`), read with the XML parser, so comments, attribute order, either quote and entity
/// escapes are handled as XML defines them. Figures that look present but cannot be used are
/// reported in `notes`.
fn pybullet_properties(xml: &str, notes: &mut Vec<String>) -> HashMap<String, f64> {
    use quick_xml::events::Event;
    let mut out = HashMap::new();
    let mut reader = quick_xml::Reader::from_str(xml);
    let mut depth = 0usize;
    let mut found = 0usize;
    loop {
        let (e, empty) = match reader.read_event() {
            Ok(Event::Start(e)) => (e, false),
            Ok(Event::Empty(e)) => (e, true),
            Ok(Event::End(_)) => {
                depth = depth.saturating_sub(1);
                continue;
            }
            Ok(Event::Eof) => break,
            Ok(_) => continue,
            // urdf-rs has accepted the file already; what this reader cannot follow is reported.
            Err(e) => {
                notes.push(format!(
                    "could not scan the file for <properties> ({e}); arm, kf, km and thrust2weight not read"
                ));
                return out;
            }
        };
        if depth == 1 && e.local_name().as_ref() == b"properties" {
            found += 1;
            if found == 1 {
                for attr in e.attributes() {
                    let Ok(attr) = attr else {
                        notes.push("<properties> has a malformed attribute; skipped".into());
                        continue;
                    };
                    let key = String::from_utf8_lossy(attr.key.local_name().as_ref()).into_owned();
                    if !PROPERTY_NAMES.contains(&key.as_str()) {
                        continue;
                    }
                    let value = attr.unescape_value().map(|v| v.trim().to_string());
                    match value.as_deref().map(str::parse::<f64>) {
                        Ok(Ok(v)) if v.is_finite() && v > 0.0 => {
                            out.insert(key, v);
                        }
                        _ => notes.push(format!(
                            "<properties {key}=…> is not a positive number ({}); not used",
                            value.as_deref().unwrap_or("unreadable")
                        )),
                    }
                }
            }
        }
        if !empty {
            depth += 1;
        }
    }
    if found > 1 {
        notes.push(format!(
            "{found} <properties> elements under <robot>: the first one was read"
        ));
    }
    if found == 0 && xml.contains("thrust2weight") {
        notes.push(
            "the file mentions thrust2weight but has no <properties> element under <robot> (in a comment, or elsewhere): not read"
                .into(),
        );
    }
    out
}

/// Loads a vehicle from URDF text. `path` only labels errors; `sidecar` supplies what URDF cannot
/// hold. Returns the vehicle and the assumptions made.
pub fn load_urdf_str(
    xml: &str,
    path: &Path,
    sidecar: &VehicleToml,
) -> Result<(VehicleParams, Vec<String>), VehicleError> {
    let robot =
        urdf_rs::read_from_string(xml).map_err(|e| urdf_err(path, format!("cannot parse: {e}")))?;
    if robot.links.is_empty() {
        return Err(urdf_err(path, "has no <link>"));
    }
    let mut notes = Vec::new();

    // Link poses in the root frame, through the joint tree.
    let children: HashSet<&str> = robot.joints.iter().map(|j| j.child.link.as_str()).collect();
    let roots: Vec<&str> = robot
        .links
        .iter()
        .map(|l| l.name.as_str())
        .filter(|n| !children.contains(n))
        .collect();
    let root = match roots.as_slice() {
        [one] => *one,
        [] => return Err(urdf_err(path, "the joints form a cycle: no root link")),
        many => {
            return Err(urdf_err(
                path,
                format!(
                    "has {} root links ({}); a vehicle is one rigid tree",
                    many.len(),
                    many.join(", ")
                ),
            ));
        }
    };
    let mut pose: HashMap<&str, Isometry3<f64>> = HashMap::new();
    pose.insert(root, Isometry3::identity());
    // Resolve in passes (the joint list need not be in tree order); at most one pass per joint.
    for _ in 0..=robot.joints.len() {
        let mut progressed = false;
        for j in &robot.joints {
            if pose.contains_key(j.child.link.as_str()) {
                continue;
            }
            if let Some(parent) = pose.get(j.parent.link.as_str()).copied() {
                pose.insert(j.child.link.as_str(), parent * pose_of(&j.origin));
                progressed = true;
            }
        }
        if !progressed {
            break;
        }
    }
    if let Some(l) = robot
        .links
        .iter()
        .find(|l| !pose.contains_key(l.name.as_str()))
    {
        return Err(urdf_err(
            path,
            format!(
                "link `{}` is not connected to the root link `{root}`",
                l.name
            ),
        ));
    }

    // Composite mass properties.
    let mut mass = 0.0;
    let mut moment = Vector3::zeros();
    for l in &robot.links {
        let m = l.inertial.mass.value;
        if !(m.is_finite() && m >= 0.0) {
            return Err(urdf_err(
                path,
                format!(
                    "link `{}` has mass {m}; masses must be finite and ≥ 0",
                    l.name
                ),
            ));
        }
        let c = pose[l.name.as_str()] * pose_of(&l.inertial.origin);
        mass += m;
        moment += m * c.translation.vector;
    }
    if mass <= 0.0 {
        return Err(urdf_err(
            path,
            "total mass is zero: no link has an <inertial> with a positive <mass> (URDF readers treat a missing <inertial> as mass 0)",
        ));
    }
    let com = moment / mass;
    let mut inertia = Matrix3::zeros();
    for l in &robot.links {
        let m = l.inertial.mass.value;
        let ii = &l.inertial.inertia;
        let local = Matrix3::new(
            ii.ixx, ii.ixy, ii.ixz, ii.ixy, ii.iyy, ii.iyz, ii.ixz, ii.iyz, ii.izz,
        );
        let frame = pose[l.name.as_str()] * pose_of(&l.inertial.origin);
        let r = frame.rotation.to_rotation_matrix().into_inner();
        let d = frame.translation.vector - com;
        inertia +=
            r * local * r.transpose() + m * (Matrix3::identity() * d.dot(&d) - d * d.transpose());
    }

    // Rotors.
    let is_rotor_name = |n: &str| {
        let n = n.to_ascii_lowercase();
        n.contains("prop") || n.contains("rotor") || n.contains("motor")
    };
    let rotor_links: Vec<&urdf_rs::Link> = match &sidecar.rotor_links {
        Some(names) => names
            .iter()
            .map(|n| {
                robot.links.iter().find(|l| &l.name == n).ok_or_else(|| {
                    urdf_err(
                        path,
                        format!("rotor link `{n}` (from the TOML rotor_links) is not in the URDF"),
                    )
                })
            })
            .collect::<Result<_, _>>()?,
        None => robot
            .links
            .iter()
            .filter(|l| is_rotor_name(&l.name))
            .collect(),
    };
    let positions: Vec<Vector3<f64>> = rotor_links
        .iter()
        .map(|l| {
            (pose[l.name.as_str()] * pose_of(&l.inertial.origin))
                .translation
                .vector
                - com
        })
        .collect();
    let positions: [Vector3<f64>; 4] = match positions.try_into() {
        Ok(p) => p,
        // The TOML gives the rotors, so the URDF's are not needed.
        Err(_) if sidecar.rotors.is_some() => [Vector3::zeros(); 4],
        Err(v) => {
            let names: Vec<&str> = rotor_links.iter().map(|l| l.name.as_str()).collect();
            return Err(urdf_err(
                path,
                format!(
                    "found {} rotor links ({}) but a quadrotor has 4; name them in the TOML `rotor_links` or give `rotors`",
                    v.len(),
                    if names.is_empty() {
                        "none".to_string()
                    } else {
                        names.join(", ")
                    }
                ),
            ));
        }
    };
    let spins = match sidecar.spins {
        Some(s) => s,
        None => {
            // Alternate signs in angular order about body z, starting with + on the first rotor.
            let angle = |p: &Vector3<f64>| p.y.atan2(p.x).rem_euclid(std::f64::consts::TAU);
            let mut order: Vec<usize> = (0..4).collect();
            let a0 = angle(&positions[0]);
            order.sort_by(|&a, &b| {
                let ka = (angle(&positions[a]) - a0).rem_euclid(std::f64::consts::TAU);
                let kb = (angle(&positions[b]) - a0).rem_euclid(std::f64::consts::TAU);
                ka.total_cmp(&kb)
            });
            let mut s = [0.0; 4];
            for (k, &i) in order.iter().enumerate() {
                s[i] = if k % 2 == 0 { 1.0 } else { -1.0 };
            }
            if sidecar.rotors.is_none() {
                notes.push(format!(
                    "spin directions not given: assumed {s:?} (alternating around the frame, first rotor +1); set `spins` in the TOML"
                ));
            }
            s
        }
    };
    let rotors = [0, 1, 2, 3].map(|i| Rotor {
        position: positions[i],
        spin: spins[i],
    });
    let props = pybullet_properties(xml, &mut notes);
    let horizontal_mean = positions.iter().map(|p| p.xy().norm()).sum::<f64>() / 4.0;
    let arm_length = props.get("arm").copied().unwrap_or(horizontal_mean);

    let (f_max, kappa) = {
        let f_max = match props.get("thrust2weight") {
            Some(t2w) => t2w * mass * GRAVITY / 4.0,
            None => {
                if sidecar.f_max.is_none() && sidecar.thrust_to_weight.is_none() {
                    notes.push(format!(
                        "F_max not given: assumed thrust-to-weight {ASSUMED_THRUST_TO_WEIGHT} (set `f_max` or `thrust_to_weight` in the TOML)"
                    ));
                }
                ASSUMED_THRUST_TO_WEIGHT * mass * GRAVITY / 4.0
            }
        };
        let kappa = match (props.get("km"), props.get("kf")) {
            (Some(km), Some(kf)) if *kf > 0.0 => km / kf,
            _ => {
                if sidecar.kappa.is_none() {
                    notes.push(format!(
                        "kappa not given: assumed {ASSUMED_KAPPA} m (set `kappa` in the TOML)"
                    ));
                }
                ASSUMED_KAPPA
            }
        };
        (f_max, kappa)
    };
    if sidecar.motor_time_constant.is_none() {
        notes.push(format!(
            "motor time constant not given: assumed {ASSUMED_MOTOR_TAU} s"
        ));
    }
    let base = VehicleParams {
        name: robot.name.clone(),
        mass,
        inertia,
        arm_length,
        rotors,
        f_max,
        kappa,
        motor_time_constant: ASSUMED_MOTOR_TAU,
        drag_linear: Vector3::zeros(),
        drag_quadratic: Vector3::zeros(),
    };
    let vehicle = apply_overrides(base, sidecar, path)?;
    vehicle.validate()?;
    Ok((vehicle, notes))
}

pub(super) fn load_urdf_file(
    path: &Path,
    sidecar: &VehicleToml,
) -> Result<(VehicleParams, Vec<String>), VehicleError> {
    let xml = std::fs::read_to_string(path).map_err(|source| VehicleError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    load_urdf_str(&xml, path, sidecar)
}

fn apply_overrides(
    mut v: VehicleParams,
    t: &VehicleToml,
    path: &Path,
) -> Result<VehicleParams, VehicleError> {
    if let Some(n) = &t.name {
        v.name = n.clone();
    }
    if let Some(m) = t.mass {
        v.mass = m;
    }
    match (t.inertia, t.inertia_matrix) {
        (Some(_), Some(_)) => {
            return Err(VehicleError::Toml {
                path: path.to_path_buf(),
                message: "give `inertia` (principal moments) or `inertia_matrix`, not both".into(),
            });
        }
        (Some(d), None) => v.inertia = Matrix3::from_diagonal(&Vector3::from(d)),
        (None, Some(m)) => v.inertia = Matrix3::from_fn(|r, c| m[r][c]),
        (None, None) => {}
    }
    if let Some(l) = t.arm_length {
        v.arm_length = l;
    }
    if let Some(rs) = &t.rotors {
        let rs: [RotorToml; 4] =
            rs.clone()
                .try_into()
                .map_err(|r: Vec<RotorToml>| VehicleError::Toml {
                    path: path.to_path_buf(),
                    message: format!("`rotors` must list exactly 4 rotors, got {}", r.len()),
                })?;
        v.rotors = rs.map(|r| Rotor {
            position: Vector3::from(r.position),
            spin: r.spin,
        });
    }
    if let Some(s) = t.spins {
        for (r, s) in v.rotors.iter_mut().zip(s) {
            r.spin = s;
        }
    }
    match (t.f_max, t.thrust_to_weight) {
        (Some(_), Some(_)) => {
            return Err(VehicleError::Toml {
                path: path.to_path_buf(),
                message: "give `f_max` or `thrust_to_weight`, not both".into(),
            });
        }
        (Some(f), None) => v.f_max = f,
        (None, Some(t2w)) => v.f_max = t2w * v.mass * GRAVITY / 4.0,
        (None, None) => {}
    }
    if let Some(k) = t.kappa {
        v.kappa = k;
    }
    if let Some(tau) = t.motor_time_constant {
        v.motor_time_constant = tau;
    }
    if let Some(d) = t.drag_linear {
        v.drag_linear = Vector3::from(d);
    }
    if let Some(d) = t.drag_quadratic {
        v.drag_quadratic = Vector3::from(d);
    }
    Ok(v)
}

/// Loads a TOML vehicle description (see [`VehicleToml`]).
pub(super) fn load_toml_file(path: &Path) -> Result<(VehicleParams, Vec<String>), VehicleError> {
    let text = std::fs::read_to_string(path).map_err(|source| VehicleError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    let t: VehicleToml = toml::from_str(&text).map_err(|e| VehicleError::Toml {
        path: path.to_path_buf(),
        message: e.to_string(),
    })?;
    load_toml(&t, path)
}

/// Builds a vehicle from a parsed TOML description; `path` locates a relative `urdf` and labels
/// errors.
pub fn load_toml(
    t: &VehicleToml,
    path: &Path,
) -> Result<(VehicleParams, Vec<String>), VehicleError> {
    match (&t.base, &t.urdf) {
        (Some(_), Some(_)) => Err(VehicleError::Toml {
            path: path.to_path_buf(),
            message: "give `base` (a preset) or `urdf` (a file), not both".into(),
        }),
        (Some(base), None) => {
            let v = apply_overrides(VehicleParams::preset(base)?, t, path)?;
            v.validate()?;
            Ok((v, Vec::new()))
        }
        (None, Some(urdf)) => {
            let resolved = if urdf.is_relative() {
                path.parent().unwrap_or(Path::new(".")).join(urdf)
            } else {
                urdf.clone()
            };
            load_urdf_file(&resolved, t)
        }
        (None, None) => {
            let missing: Vec<&str> = [
                ("mass", t.mass.is_none()),
                ("inertia", t.inertia.is_none() && t.inertia_matrix.is_none()),
                ("arm_length", t.arm_length.is_none()),
                ("rotors", t.rotors.is_none()),
                ("f_max", t.f_max.is_none() && t.thrust_to_weight.is_none()),
                ("kappa", t.kappa.is_none()),
            ]
            .iter()
            .filter(|(_, m)| *m)
            .map(|(n, _)| *n)
            .collect();
            if !missing.is_empty() {
                return Err(VehicleError::Toml {
                    path: path.to_path_buf(),
                    message: format!(
                        "without `base` or `urdf` the file must give every parameter; missing: {}",
                        missing.join(", ")
                    ),
                });
            }
            let mut notes = Vec::new();
            if t.motor_time_constant.is_none() {
                notes.push(
                    "motor time constant not given: assumed 0 s (instantaneous motors)".to_string(),
                );
            }
            let blank = VehicleParams {
                name: path
                    .file_stem()
                    .and_then(|s| s.to_str())
                    .unwrap_or("vehicle")
                    .to_string(),
                mass: 0.0,
                inertia: Matrix3::zeros(),
                arm_length: 0.0,
                rotors: [Rotor {
                    position: Vector3::zeros(),
                    spin: 1.0,
                }; 4],
                f_max: 0.0,
                kappa: 0.0,
                motor_time_constant: 0.0,
                drag_linear: Vector3::zeros(),
                drag_quadratic: Vector3::zeros(),
            };
            let v = apply_overrides(blank, t, path)?;
            v.validate()?;
            Ok((v, notes))
        }
    }
}
