//! One error type for the whole library. Library code returns these; only the CLI prints them.

use std::path::PathBuf;

/// Everything that can go wrong, each variant saying *where*.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum Error {
    /// A scene or mesh file could not be read.
    #[error("{}: {}", path.display(), plain(source))]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    /// A scene file is malformed or holds a value out of range. `location` is
    /// `file:line:column` or `file: field` so the user can go straight to it.
    #[error("{location}: {message}")]
    Scene { location: String, message: String },
    /// An OBJ/MTL mesh could not be loaded.
    #[error("{path}: {message}")]
    Mesh { path: PathBuf, message: String },
    /// The Vulkan loader or a driver is missing.
    #[error("{0}")]
    NoVulkan(String),
    /// A Vulkan call failed.
    #[error("Vulkan error in {call}: {result}")]
    Vulkan {
        call: &'static str,
        result: ash::vk::Result,
    },
    /// GPU memory allocation failed.
    #[error("GPU memory allocation `{name}` failed: {source}")]
    Allocation {
        name: String,
        #[source]
        source: gpu_allocator::AllocationError,
    },
    /// GLSL did not compile; the message names file and line.
    #[error("GLSL compile error in {file}:\n{message}")]
    ShaderCompile { file: String, message: String },
    /// A request the device cannot satisfy (image too large, too many lights for a buffer...).
    #[error("{0}")]
    Limit(String),
    /// An image could not be written.
    #[error("writing {path}: {message}")]
    Output { path: PathBuf, message: String },
    /// Invalid argument to a library call.
    #[error("{0}")]
    Invalid(String),
    /// A broken invariant of this crate (a pass without the resource its plan gave it): a
    /// bug to report, never the caller's input.
    #[error("internal error (a bug in deferred-phong, please report it): {0}")]
    Internal(String),
}

pub type Result<T, E = Error> = std::result::Result<T, E>;

/// An I/O error in words a user reads, without Rust's or the OS's wording ("entity not
/// found", "(os error 2)"); the OS's own text for anything else.
pub fn plain(e: &std::io::Error) -> String {
    use std::io::ErrorKind as K;
    let text = match e.kind() {
        K::NotFound => "no such file or folder",
        K::PermissionDenied => "permission denied",
        K::AlreadyExists => "already exists",
        K::IsADirectory => "is a folder, not a file",
        K::NotADirectory => "a part of the path is a file, not a folder",
        K::DirectoryNotEmpty => "the folder is not empty",
        K::ReadOnlyFilesystem => "the file system is read-only",
        K::StorageFull => "no space left on the device",
        K::InvalidFilename => "the name is too long or not valid",
        K::UnexpectedEof => "the file ends too early",
        K::InvalidData => "the file is not valid text (UTF-8)",
        _ => {
            // The OS's text, less its "(os error N)".
            let t = e.to_string();
            return match t.rfind(" (os error") {
                Some(i) => t[..i].to_string(),
                None => t,
            };
        }
    };
    text.to_string()
}

/// Attach the name of the failing Vulkan entry point to a `vk::Result`.
pub(crate) trait VkContext<T> {
    fn vk(self, call: &'static str) -> Result<T>;
}

impl<T> VkContext<T> for std::result::Result<T, ash::vk::Result> {
    fn vk(self, call: &'static str) -> Result<T> {
        self.map_err(|result| Error::Vulkan { call, result })
    }
}

impl From<ash::vk::Result> for Error {
    fn from(result: ash::vk::Result) -> Self {
        Error::Vulkan {
            call: "vulkan",
            result,
        }
    }
}
