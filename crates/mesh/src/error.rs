//! Typed errors of mesh loading: every message names the file and where in it.

use std::fmt;
use std::path::PathBuf;

/// Where in a file a problem was found, so a user can open the file and look.
#[derive(Clone, Debug, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Location {
    /// The file as a whole (empty, no faces, unknown format).
    File,
    /// A 1-based line of a text file.
    Line(usize),
    /// The header of a PLY/OFF/STL file.
    Header,
    /// The `index`-th (0-based) element of a kind (`vertex`, `face`, `facet`...) in a
    /// binary file, or a triangle after reading.
    Element {
        /// Element kind, e.g. `vertex`, `face`, `facet`.
        name: String,
        /// 0-based element number.
        index: usize,
    },
}

impl Location {
    /// `"line 4: "` and the like; empty for [`Location::File`] (the path says it all).
    fn prefix(&self) -> String {
        match self {
            Location::File => String::new(),
            other => format!("{other}: "),
        }
    }
}

impl fmt::Display for Location {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Location::File => write!(f, "file"),
            Location::Line(l) => write!(f, "line {l}"),
            Location::Header => write!(f, "header"),
            Location::Element { name, index } => write!(f, "{name} {index}"),
        }
    }
}

/// What is wrong, without the where (see [`MeshError`]).
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum Problem {
    /// The file has no bytes (or only whitespace/comments).
    #[error("the file is empty")]
    Empty,
    /// Neither extension nor content says which mesh format this is.
    #[error("unknown mesh format (expected .obj, .off, .ply, .stl or .xyz)")]
    UnknownFormat,
    /// After reading and repair no triangle is left.
    #[error("no faces")]
    NoFaces,
    /// A token or line that does not follow the format.
    #[error("{0}")]
    Syntax(String),
    /// A face refers to a vertex that does not exist.
    #[error("face index {index} out of range (the file has {vertices} vertices)")]
    IndexOutOfRange {
        /// The index as written in the file (OBJ: 1-based or negative).
        index: i64,
        /// Number of vertices available.
        vertices: usize,
    },
    /// A coordinate is NaN or infinite.
    #[error("coordinate is NaN or infinite")]
    NonFinite,
    /// A header count that the body does not match.
    #[error("header says {header} {what}, the body has {found}")]
    CountMismatch {
        /// What is counted (`vertices`, `faces`, `triangles`).
        what: &'static str,
        /// Count in the header.
        header: usize,
        /// Count found.
        found: usize,
    },
    /// Binary data ends before the header's counts are satisfied.
    #[error("truncated: data ends here ({0})")]
    Truncated(String),
    /// A valid file that uses a feature heatseek does not read.
    #[error("unsupported: {0}")]
    Unsupported(String),
    /// A point cloud (no faces) with too few distinct points for a spectrum.
    #[error(
        "a point cloud of {points} distinct point(s) is too small: at least {min} are needed \
         (each point's Laplacian is built from its {neighbours} nearest neighbours)"
    )]
    TooFewPoints {
        /// Distinct points in the file.
        points: usize,
        /// The minimum ([`crate::cloud::MIN_CLOUD_POINTS`]).
        min: usize,
        /// The neighbourhood size ([`crate::cloud::CLOUD_NEIGHBOURS`]).
        neighbours: usize,
    },
}

/// The kind of a [`MeshError`], for callers (and tests) that branch on it.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum ErrorKind {
    /// The file cannot be opened or read.
    Io,
    /// See [`Problem::Empty`].
    Empty,
    /// See [`Problem::UnknownFormat`].
    UnknownFormat,
    /// See [`Problem::NoFaces`].
    NoFaces,
    /// See [`Problem::Syntax`].
    Syntax,
    /// See [`Problem::IndexOutOfRange`].
    IndexOutOfRange,
    /// See [`Problem::NonFinite`].
    NonFinite,
    /// See [`Problem::CountMismatch`].
    CountMismatch,
    /// See [`Problem::Truncated`].
    Truncated,
    /// See [`Problem::Unsupported`].
    Unsupported,
    /// See [`Problem::TooFewPoints`].
    TooFewPoints,
}

/// A mesh file that is refused. `Display` reads `path: where: what`.
#[derive(Debug, thiserror::Error)]
pub enum MeshError {
    /// Opening or reading the file failed.
    #[error("{}: cannot read: {source}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// The OS error.
        #[source]
        source: std::io::Error,
    },
    /// The content is not a usable mesh.
    #[error("{}: {}{problem}", path.display(), at.prefix())]
    Invalid {
        /// The file (`<bytes>` when read from memory).
        path: PathBuf,
        /// Where in the file.
        at: Location,
        /// What is wrong.
        problem: Problem,
    },
}

impl MeshError {
    /// An [`MeshError::Invalid`] for in-memory data (path `<bytes>`, see [`Self::with_path`]).
    pub(crate) fn at(at: Location, problem: Problem) -> Self {
        MeshError::Invalid {
            path: PathBuf::from("<bytes>"),
            at,
            problem,
        }
    }

    pub(crate) fn line(line: usize, problem: Problem) -> Self {
        Self::at(Location::Line(line), problem)
    }

    pub(crate) fn syntax_line(line: usize, msg: impl Into<String>) -> Self {
        Self::at(Location::Line(line), Problem::Syntax(msg.into()))
    }

    pub(crate) fn element(name: &str, index: usize, problem: Problem) -> Self {
        Self::at(
            Location::Element {
                name: name.to_string(),
                index,
            },
            problem,
        )
    }

    /// The same error, naming `path` as the file.
    pub fn with_path(self, p: impl Into<PathBuf>) -> Self {
        match self {
            MeshError::Io { source, .. } => MeshError::Io {
                path: p.into(),
                source,
            },
            MeshError::Invalid { at, problem, .. } => MeshError::Invalid {
                path: p.into(),
                at,
                problem,
            },
        }
    }

    /// The kind of error, for branching without matching on the message.
    pub fn kind(&self) -> ErrorKind {
        match self {
            MeshError::Io { .. } => ErrorKind::Io,
            MeshError::Invalid { problem, .. } => match problem {
                Problem::Empty => ErrorKind::Empty,
                Problem::UnknownFormat => ErrorKind::UnknownFormat,
                Problem::NoFaces => ErrorKind::NoFaces,
                Problem::Syntax(_) => ErrorKind::Syntax,
                Problem::IndexOutOfRange { .. } => ErrorKind::IndexOutOfRange,
                Problem::NonFinite => ErrorKind::NonFinite,
                Problem::CountMismatch { .. } => ErrorKind::CountMismatch,
                Problem::Truncated(_) => ErrorKind::Truncated,
                Problem::Unsupported(_) => ErrorKind::Unsupported,
                Problem::TooFewPoints { .. } => ErrorKind::TooFewPoints,
            },
        }
    }

    /// Where in the file, when known.
    pub fn location(&self) -> Option<&Location> {
        match self {
            MeshError::Io { .. } => None,
            MeshError::Invalid { at, .. } => Some(at),
        }
    }
}
