//! Error types shared by the APS crates.
//!
//! Each area has its own enum so a caller can match on what went wrong; [`Error`] gathers them
//! for code that handles any core failure the same way.

use std::path::PathBuf;

/// Any error raised by `aps-core`.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// A flower map could not be read, written or built.
    #[error(transparent)]
    Map(#[from] MapError),
    /// Vehicle parameters are invalid or could not be loaded.
    #[error(transparent)]
    Vehicle(#[from] VehicleError),
    /// A trajectory is malformed or could not be written.
    #[error(transparent)]
    Trajectory(#[from] TrajectoryError),
}

/// Where in an input a map error was found.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Location {
    /// A 1-based line of a CSV file.
    Line(usize),
    /// A 0-based feature of a GeoJSON FeatureCollection.
    Feature(usize),
    /// A 0-based index into a list given in code.
    Index(usize),
}

impl std::fmt::Display for Location {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Location::Line(n) => write!(f, "line {n}"),
            Location::Feature(n) => write!(f, "feature {n}"),
            Location::Index(n) => write!(f, "flower {n}"),
        }
    }
}

/// Errors about flower maps and their files.
#[derive(Debug, thiserror::Error)]
pub enum MapError {
    /// The file could not be opened, read or written.
    #[error("cannot access flower map {path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The underlying I/O error.
        source: std::io::Error,
    },
    /// A CSV header is missing a required column or names one twice.
    #[error(
        "CSV header (line 1): {message}; expected a header such as `x,y,z,id` (x and y required)"
    )]
    Header {
        /// What is wrong with the header.
        message: String,
    },
    /// A value in a data row is missing, not a number, not finite or out of range.
    #[error("{at}, field `{field}`: {message}")]
    Field {
        /// Where: a 1-based CSV line, a 0-based GeoJSON feature, or a list index.
        at: Location,
        /// The column or property name.
        field: String,
        /// What is wrong with it.
        message: String,
    },
    /// The same id appears on two flowers.
    #[error("{at}: duplicate flower id {id} (first used at {first}); ids must be unique")]
    DuplicateId {
        /// The repeated id.
        id: u32,
        /// Where it appears again.
        at: Location,
        /// Where it first appeared.
        first: Location,
    },
    /// The file holds no flowers.
    #[error("the flower map is empty: it must contain at least one flower")]
    Empty,
    /// The file is not well-formed (CSV quoting, JSON syntax, wrong GeoJSON structure).
    #[error("malformed {format} at {location}: {message}")]
    Syntax {
        /// `CSV` or `GeoJSON`.
        format: &'static str,
        /// Where the problem is (line or JSON path).
        location: String,
        /// What the parser said.
        message: String,
    },
    /// The file extension does not name a known format.
    #[error("cannot tell the map format of {path}: use a .csv, .geojson or .json file")]
    UnknownFormat {
        /// The file.
        path: PathBuf,
    },
    /// Generator settings are out of range.
    #[error("invalid generator setting `{setting}`: {message}")]
    Generator {
        /// The setting's name.
        setting: &'static str,
        /// What is wrong.
        message: String,
    },
}

/// Errors about vehicle parameters and their files.
#[derive(Debug, thiserror::Error)]
pub enum VehicleError {
    /// The file could not be read.
    #[error("cannot read vehicle file {path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The underlying I/O error.
        source: std::io::Error,
    },
    /// The URDF could not be parsed or describes no usable vehicle.
    #[error("URDF {path}: {message}")]
    Urdf {
        /// The file (or `<string>`).
        path: PathBuf,
        /// What is wrong.
        message: String,
    },
    /// The TOML sidecar could not be parsed.
    #[error("vehicle TOML {path}: {message}")]
    Toml {
        /// The file.
        path: PathBuf,
        /// What the parser said.
        message: String,
    },
    /// A parameter is physically impossible.
    #[error("invalid vehicle parameter `{parameter}`: {message}")]
    Invalid {
        /// The parameter's name.
        parameter: &'static str,
        /// Why it is rejected, and what a valid value looks like.
        message: String,
    },
    /// No preset of that name exists.
    #[error("unknown vehicle preset `{name}`; known presets: {known}")]
    UnknownPreset {
        /// The name asked for.
        name: String,
        /// The preset names that exist.
        known: String,
    },
}

/// Errors about trajectories.
#[derive(Debug, thiserror::Error)]
pub enum TrajectoryError {
    /// Times, states and controls have different lengths.
    #[error(
        "trajectory has {times} times, {states} states and {controls} controls; they must be equal"
    )]
    LengthMismatch {
        /// Number of times.
        times: usize,
        /// Number of states.
        states: usize,
        /// Number of controls.
        controls: usize,
    },
    /// Times are not strictly increasing.
    #[error(
        "trajectory times must increase strictly: t[{index}] = {value} does not exceed the previous time"
    )]
    NotIncreasing {
        /// The offending index.
        index: usize,
        /// Its time.
        value: f64,
    },
    /// A value is NaN or infinite.
    #[error("trajectory node {index} has a non-finite {what}")]
    NonFinite {
        /// The node.
        index: usize,
        /// `time`, `state` or `control`.
        what: &'static str,
    },
    /// Writing failed.
    #[error("cannot write trajectory: {0}")]
    Write(String),
}
