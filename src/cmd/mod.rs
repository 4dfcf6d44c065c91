//! The commands of `aps`, one module each, and what they share: the parsers of option values
//! and the atomic file writer.

pub mod field;
pub mod launch;
pub mod map;
pub mod mission;
pub mod node;
pub mod plan;
pub mod qfcp;
pub mod vehicle;

use std::path::Path;

use anyhow::{Context, Result, bail};
use nalgebra::Point3;

use aps::core::clock::MAX_SECONDS;
use aps::core::flowers::{DEFAULT_FLOWER_HEIGHT, GeoOrigin};

pub fn parse_point(s: &str) -> Result<Point3<f64>, String> {
    let v: Vec<f64> = s
        .split(',')
        .map(|t| {
            t.trim()
                .parse::<f64>()
                .map_err(|_| format!("`{t}` is not a number"))
        })
        .collect::<Result<_, _>>()?;
    let p = match v.as_slice() {
        [x, y] => Point3::new(*x, *y, DEFAULT_FLOWER_HEIGHT),
        [x, y, z] => Point3::new(*x, *y, *z),
        _ => return Err(format!("expected X,Y or X,Y,Z in metres, got `{s}`")),
    };
    if p.iter().any(|c| !c.is_finite()) {
        return Err(format!("coordinates must be finite, got `{s}`"));
    }
    Ok(p)
}

/// A duration option in seconds: finite, positive and at most [`MAX_SECONDS`].
pub fn parse_seconds(s: &str) -> Result<f64, String> {
    let t: f64 = s
        .trim()
        .parse()
        .map_err(|_| format!("`{s}` is not a number of seconds"))?;
    if !(t.is_finite() && t > 0.0 && t <= MAX_SECONDS) {
        return Err(format!(
            "must be a positive number of seconds up to {MAX_SECONDS:e}, got `{s}`"
        ));
    }
    Ok(t)
}

/// A duration option as a [`std::time::Duration`] (see [`parse_seconds`]).
pub fn parse_duration(s: &str) -> Result<std::time::Duration, String> {
    let t = parse_seconds(s)?;
    std::time::Duration::try_from_secs_f64(t).map_err(|e| format!("`{s}`: {e}"))
}

pub fn parse_point3(s: &str) -> Result<Point3<f64>, String> {
    let p = parse_point(s)?;
    if s.split(',').count() != 3 {
        return Err(format!("expected X,Y,Z in metres, got `{s}`"));
    }
    Ok(p)
}

pub fn parse_origin(s: &str) -> Result<GeoOrigin, String> {
    let parts: Vec<&str> = s.split(',').map(str::trim).collect();
    let [lat, lon] = parts.as_slice() else {
        return Err(format!("expected LAT,LON in degrees, got `{s}`"));
    };
    let origin = GeoOrigin {
        lat: lat
            .parse()
            .map_err(|_| format!("latitude `{lat}` is not a number"))?,
        lon: lon
            .parse()
            .map_err(|_| format!("longitude `{lon}` is not a number"))?,
    };
    origin.validate().map_err(|e| e.to_string())?;
    Ok(origin)
}

/// The temporary file next to `path` that a new version of it is written to before it is
/// moved into place (same folder, so the move is a rename).
pub fn temporary_path(path: &Path) -> Result<std::path::PathBuf> {
    let dir = path
        .parent()
        .filter(|p| !p.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    let name = path
        .file_name()
        .context("the output path has no file name")?;
    Ok(dir.join(format!(
        ".{}.tmp-{}",
        name.to_string_lossy(),
        std::process::id()
    )))
}

/// Writes `text` to `path` through a temporary file in the same folder, so an existing file is
/// either replaced whole or left untouched. Without `force` an existing file is an error.
pub fn write_atomically(path: &Path, text: &str, force: bool) -> Result<()> {
    if path.exists() && !force {
        bail!(
            "{} already exists; pass --force to overwrite it",
            path.display()
        );
    }
    let tmp = temporary_path(path)?;
    std::fs::write(&tmp, text).with_context(|| format!("cannot write {}", tmp.display()))?;
    std::fs::rename(&tmp, path).with_context(|| {
        let _ = std::fs::remove_file(&tmp);
        format!("cannot move the new file to {}", path.display())
    })?;
    Ok(())
}

/// Installs `handler` for Ctrl-C and SIGTERM (ctrlc's `termination` feature). A failure is an
/// error, not ignored: without the handler an interrupt would kill the process without
/// finishing its outputs, which the commands promise.
pub fn on_interrupt(handler: impl FnMut() + Send + 'static) -> anyhow::Result<()> {
    ctrlc::set_handler(handler).context(
        "cannot install the Ctrl-C / SIGTERM handler (an interrupt would then kill the process without finishing its outputs)",
    )
}

/// Tells what a new node of the bus cleaned up of an earlier run killed (`kill -9` leaves its
/// node records and shared memory behind; a new node removes them), so that the clean-up the
/// runtime relies on is seen, and a failed one is not silent.
pub fn report_clean_up(bus: &aps::runtime::bus::Bus, node: &str) {
    let (removed, failed) = bus.cleaned_up();
    if removed > 0 {
        eprintln!("{node}: removed the records of {removed} dead nodes (an earlier run killed)");
    }
    if failed > 0 {
        eprintln!(
            "warning: {node}: could not remove the records of {failed} dead nodes (another node starting at the same time may have removed them first, or they are another user's); they do not block this mission"
        );
    }
}
