//! Reading the files of a solve folder safely: only regular files (a FIFO would block the
//! reader for ever, a device such as `/dev/zero` would never end), read once into memory, with
//! their SHA-256.

use crate::PolicyError;
use sha2::{Digest, Sha256};
use std::fs::File;
use std::io::Read;
use std::path::Path;

/// Opens `path` for reading only if it is a regular file (after following symbolic links):
/// a FIFO, a socket, a device or a folder is refused with an error naming the file and what
/// it is. The file is opened without blocking (`O_NONBLOCK`), so that a FIFO is refused
/// instead of waiting for a writer; on a regular file the flag changes nothing.
pub fn open_regular(path: &Path) -> Result<File, PolicyError> {
    let mut options = std::fs::OpenOptions::new();
    options.read(true);
    #[cfg(unix)]
    {
        use std::os::unix::fs::OpenOptionsExt;
        options.custom_flags(libc::O_NONBLOCK);
    }
    let file = options.open(path).map_err(|e| PolicyError::io(path, e))?;
    let meta = file.metadata().map_err(|e| PolicyError::io(path, e))?;
    if !meta.is_file() {
        return Err(PolicyError::NotRegular {
            path: path.to_path_buf(),
            kind: file_kind(&meta),
        });
    }
    Ok(file)
}

/// What kind of file `meta` describes, for messages ("a folder", "a FIFO", …).
fn file_kind(meta: &std::fs::Metadata) -> &'static str {
    let t = meta.file_type();
    if t.is_dir() {
        return "a folder";
    }
    #[cfg(unix)]
    {
        use std::os::unix::fs::FileTypeExt;
        if t.is_fifo() {
            return "a FIFO";
        }
        if t.is_char_device() {
            return "a character device";
        }
        if t.is_block_device() {
            return "a block device";
        }
        if t.is_socket() {
            return "a socket";
        }
    }
    "not a regular file"
}

/// Size in bytes and SHA-256 (64 lowercase hex digits) of the regular file `path`, streamed.
pub fn file_digest(path: &Path) -> Result<(u64, String), PolicyError> {
    let mut f = open_regular(path)?;
    let mut h = Sha256::new();
    let mut buf = vec![0u8; 1 << 20];
    let mut n = 0u64;
    loop {
        let k = match f.read(&mut buf) {
            Ok(k) => k,
            Err(e) if e.kind() == std::io::ErrorKind::Interrupted => continue,
            Err(e) => return Err(PolicyError::io(path, e)),
        };
        if k == 0 {
            break;
        }
        h.update(&buf[..k]);
        n += k as u64;
    }
    Ok((n, hex(&h.finalize())))
}

/// SHA-256 of `bytes`, as 64 lowercase hex digits.
pub fn sha256_hex(bytes: &[u8]) -> String {
    hex(&Sha256::digest(bytes))
}

fn hex(d: &[u8]) -> String {
    d.iter().map(|b| format!("{b:02x}")).collect()
}

/// One cache line of an [`AlignedBytes`] buffer.
#[derive(Clone, Copy)]
#[repr(C, align(64))]
struct Line([u8; 64]);

/// Bytes of a file read into memory, 64-byte aligned: a 64-byte aligned offset into it
/// (where a policy file's V\* starts) is aligned for `f32` and starts a cache line, as in a
/// memory map of the file.
pub(crate) struct AlignedBytes {
    pages: Vec<Line>,
    len: usize,
}

impl AlignedBytes {
    /// The bytes.
    pub(crate) fn as_slice(&self) -> &[u8] {
        // SAFETY: `pages` (cache lines) holds at least `len` initialised bytes (`read_aligned` sizes it so);
        // u8 has alignment 1.
        unsafe { std::slice::from_raw_parts(self.pages.as_ptr().cast::<u8>(), self.len) }
    }
}

/// Reads the whole regular file `path` into memory (refusing one longer than `max` bytes
/// before allocating). The file is read to its end, so a file that grows or shrinks while
/// it is read gives the bytes actually read, never a fault.
pub(crate) fn read_aligned(path: &Path, max: u64) -> Result<AlignedBytes, PolicyError> {
    let mut f = open_regular(path)?;
    let len = f.metadata().map_err(|e| PolicyError::io(path, e))?.len();
    if len > max {
        return Err(PolicyError::Header {
            path: path.to_path_buf(),
            what: format!("{len} bytes, more than the {max} this reader accepts"),
        });
    }
    let io = |e| PolicyError::io(path, e);
    // one byte more than the file, so that a file grown since `metadata` is noticed
    let pages_needed = (len as usize + 1).div_ceil(64);
    let mut pages: Vec<Line> = Vec::new();
    pages.try_reserve_exact(pages_needed).map_err(|_| {
        io(std::io::Error::other(format!(
            "cannot allocate {len} bytes to read it"
        )))
    })?;
    pages.resize(pages_needed, Line([0; 64]));
    let cap = pages.len() * 64;
    // SAFETY: the lines are initialised (zeroed) and `cap` bytes long; u8 has alignment 1.
    let buf = unsafe { std::slice::from_raw_parts_mut(pages.as_mut_ptr().cast::<u8>(), cap) };
    let mut filled = 0usize;
    loop {
        if filled == cap {
            // longer than it was when opened: refuse rather than chase it
            return Err(io(std::io::Error::other(
                "the file grew while it was read (is it being written?)",
            )));
        }
        match f.read(&mut buf[filled..]) {
            Ok(0) => break,
            Ok(k) => filled += k,
            Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
            Err(e) => return Err(io(e)),
        }
    }
    Ok(AlignedBytes { pages, len: filled })
}
