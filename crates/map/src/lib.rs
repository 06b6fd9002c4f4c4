//! Occupancy-grid maps in the ROS `map_server` format and their distance transform.
//!
//! A map is a YAML file ([`MapYaml`]: `image`, `resolution`, `origin`, `occupied_thresh`,
//! `free_thresh`, `negate`, optional `mode: trinary`) naming a PGM image (binary `P5` or ASCII
//! `P2`, 8 or 16 bit). **Units are those of ROS: metres and radians.** As in `map_server`'s
//! trinary mode, a pixel of value `v` (scaled to 0..=255) has occupancy probability
//! `p = (255 − v) / 255` (`p = v / 255` when `negate` is 1); `p > occupied_thresh` is
//! occupied, `p < free_thresh` is free, anything else unknown. The image's top row is the
//! map's largest y: cell `(ix, iy)` of an [`OccupancyMap`] has its lower-left corner at
//! `origin + (ix, iy) · resolution`.
//!
//! [`distance_transform`] gives, for every cell, the exact Euclidean distance from its centre
//! to the nearest centre of an obstacle cell (Felzenszwalb and Huttenlocher's two-pass
//! algorithm, O(cells)).
//!
//! [`ObstacleGrid`] and [`FreeSpaceMap`] say where a robot may stand; [`Lidar`] is a simulated
//! 2-D laser range finder on the grid (ray casting with the beam model's noise; `lidar`).
//!
//! Every error names the file and, where there is one, the field.

use serde::Deserialize;
use std::path::{Path, PathBuf};

mod lidar;
mod synthetic;
pub use lidar::{FreeSpaceMap, Lidar, LidarConfig, ObstacleGrid, Scan};

/// Largest map accepted, in cells (a 32 768 × 32 768 map).
pub const MAX_CELLS: usize = 1 << 30;

/// Errors of map loading.
#[derive(Debug, thiserror::Error)]
pub enum MapError {
    /// A file could not be read.
    #[error("{path}: cannot read: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The cause.
        source: std::io::Error,
    },
    /// The YAML file is not valid YAML of the expected shape.
    #[error("{path}: not a map YAML: {what}")]
    Yaml {
        /// The file.
        path: PathBuf,
        /// The parser's message.
        what: String,
    },
    /// A field of the YAML file has a bad value.
    #[error("{path}: field `{field}`: expected {expected}, got {got}")]
    Field {
        /// The file.
        path: PathBuf,
        /// The field.
        field: &'static str,
        /// What was expected.
        expected: &'static str,
        /// The value found.
        got: String,
    },
    /// A configuration field (of the lidar, say) has a bad value.
    #[error("field `{field}`: expected {expected}, got {got}")]
    Invalid {
        /// The field.
        field: String,
        /// What was expected.
        expected: &'static str,
        /// The value found.
        got: String,
    },
    /// The image is not a PGM file this reader understands, or is damaged.
    #[error("{path}: bad PGM image: {what}")]
    Pgm {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        what: String,
    },
}

/// The fields of a `map_server` YAML file, as written (metres and radians).
#[derive(Debug, Clone, PartialEq, Deserialize)]
pub struct MapYaml {
    /// The image file, relative to the YAML file's folder unless absolute.
    pub image: String,
    /// Cell size \[m\].
    pub resolution: f64,
    /// Pose of the lower-left pixel's lower-left corner: x \[m\], y \[m\], yaw \[rad\].
    pub origin: Vec<f64>,
    /// Occupancy probability above which a cell is occupied.
    pub occupied_thresh: f64,
    /// Occupancy probability below which a cell is free.
    pub free_thresh: f64,
    /// 1 (or `true`) to invert the image's meaning (white occupied).
    #[serde(default)]
    pub negate: Negate,
    /// Interpretation mode; only `trinary` (the default) is supported.
    #[serde(default)]
    pub mode: Option<String>,
}

/// `negate` as ROS writes it: 0 / 1, or a boolean.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize)]
#[serde(untagged)]
pub enum Negate {
    /// `0` or `1` (anything else is refused).
    Int(i64),
    /// `false` or `true`.
    Bool(bool),
    /// Absent: 0.
    #[default]
    #[serde(skip)]
    Absent,
}

/// What a cell of the map is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Occupancy {
    /// Free space.
    Free,
    /// An obstacle.
    Occupied,
    /// Neither (between the thresholds).
    Unknown,
}

/// A checked occupancy grid, in metres.
#[derive(Debug, Clone, PartialEq)]
pub struct OccupancyMap {
    width: usize,
    height: usize,
    resolution: f64,
    origin: [f64; 2],
    /// Row-major by x then y: `cells[ix * height + iy]`, `iy = 0` the bottom row.
    cells: Vec<Occupancy>,
}

impl OccupancyMap {
    /// A map of `width × height` cells of `resolution` metres whose lower-left corner is at
    /// `origin` (m); `cell(ix, iy)` gives the occupancy (x then y, y upwards).
    pub fn from_fn(
        width: usize,
        height: usize,
        resolution: f64,
        origin: [f64; 2],
        cell: impl Fn(usize, usize) -> Occupancy,
    ) -> Self {
        let mut cells = Vec::with_capacity(width * height);
        for ix in 0..width {
            for iy in 0..height {
                cells.push(cell(ix, iy));
            }
        }
        Self {
            width,
            height,
            resolution,
            origin,
            cells,
        }
    }

    /// Loads a map from its YAML file (and the image it names). Both must be regular files
    /// (a folder or a device as the image is named as such, not "not found").
    pub fn load(yaml: &Path) -> Result<Self, MapError> {
        let text = read_regular(yaml)?;
        let text = String::from_utf8(text).map_err(|e| MapError::Yaml {
            path: yaml.to_path_buf(),
            what: format!(
                "not UTF-8 text (invalid byte at offset {})",
                e.utf8_error().valid_up_to()
            ),
        })?;
        let y = parse_yaml(&text, yaml)?;
        let t = Thresholds::check(&y, yaml)?;
        let image = image_of(&y, yaml);
        match std::fs::metadata(&image) {
            Ok(m) if m.is_file() => {}
            Ok(m) => {
                return Err(MapError::Field {
                    path: yaml.to_path_buf(),
                    field: "image",
                    expected: "a regular image file",
                    got: format!(
                        "{} ({})",
                        image.display(),
                        if m.is_dir() {
                            "a folder"
                        } else {
                            "not a regular file"
                        }
                    ),
                });
            }
            Err(_) => {
                return Err(MapError::Field {
                    path: yaml.to_path_buf(),
                    field: "image",
                    expected: "an existing image file",
                    got: format!("{} (not found)", image.display()),
                });
            }
        }
        let bytes = read_regular(&image)?;
        Self::from_checked(&t, image, &bytes)
    }

    /// A map from the text of its YAML file and the bytes of its image (what [`load`](Self::load)
    /// reads; `yaml` names the file in errors and the image is not opened). Every check of
    /// `load` but the files' own.
    pub fn from_parts(yaml_text: &str, yaml: &Path, image: &[u8]) -> Result<Self, MapError> {
        let y = parse_yaml(yaml_text, yaml)?;
        let t = Thresholds::check(&y, yaml)?;
        Self::from_checked(&t, image_of(&y, yaml), image)
    }

    /// The map of checked YAML fields and the bytes of the image at `image_path` (named in
    /// errors).
    fn from_checked(t: &Thresholds, image_path: PathBuf, image: &[u8]) -> Result<Self, MapError> {
        let pgm = Pgm::parse(image).map_err(|what| MapError::Pgm {
            path: image_path,
            what,
        })?;
        Ok(Self::from_pgm(&pgm, t))
    }

    fn from_pgm(pgm: &Pgm, t: &Thresholds) -> Self {
        let (w, h) = (pgm.width, pgm.height);
        Self::from_fn(w, h, t.resolution, t.origin, |ix, iy| {
            // Image row 0 is the top (largest y).
            let v = pgm.pixels[(h - 1 - iy) * w + ix] as f64;
            let p = if t.negate {
                v / 255.0
            } else {
                (255.0 - v) / 255.0
            };
            if p > t.occupied {
                Occupancy::Occupied
            } else if p < t.free {
                Occupancy::Free
            } else {
                Occupancy::Unknown
            }
        })
    }

    /// Cells along x.
    pub fn width(&self) -> usize {
        self.width
    }
    /// Cells along y.
    pub fn height(&self) -> usize {
        self.height
    }
    /// Cell size \[m\].
    pub fn resolution(&self) -> f64 {
        self.resolution
    }
    /// Lower-left corner of cell (0, 0) \[m\].
    pub fn origin(&self) -> [f64; 2] {
        self.origin
    }
    /// Occupancy of cell `(ix, iy)` (`iy = 0` the bottom row).
    pub fn get(&self, ix: usize, iy: usize) -> Occupancy {
        self.cells[ix * self.height + iy]
    }
    /// All cells, `ix * height + iy`.
    pub fn cells(&self) -> &[Occupancy] {
        &self.cells
    }
    /// Centre of cell `(ix, iy)` \[m\].
    pub fn centre(&self, ix: usize, iy: usize) -> [f64; 2] {
        [
            self.origin[0] + (ix as f64 + 0.5) * self.resolution,
            self.origin[1] + (iy as f64 + 0.5) * self.resolution,
        ]
    }
    /// The cell holding point `(x, y)` \[m\], if on the map.
    pub fn cell_of(&self, x: f64, y: f64) -> Option<(usize, usize)> {
        let fx = (x - self.origin[0]) / self.resolution;
        let fy = (y - self.origin[1]) / self.resolution;
        (fx >= 0.0 && fy >= 0.0 && fx < self.width as f64 && fy < self.height as f64)
            .then_some((fx as usize, fy as usize))
    }

    /// The map as `map_server` files: the YAML text naming `image` and the `P5` PGM bytes
    /// (occupied 0, free 254, unknown 205, as `map_saver` writes them). Loading them back
    /// gives the same cells, resolution and origin.
    pub fn encode(&self, image: &str) -> (String, Vec<u8>) {
        let mut bytes = format!("P5\n{} {}\n255\n", self.width, self.height).into_bytes();
        bytes.reserve(self.width * self.height);
        for row in (0..self.height).rev() {
            for ix in 0..self.width {
                bytes.push(match self.get(ix, row) {
                    Occupancy::Occupied => 0,
                    Occupancy::Free => 254,
                    Occupancy::Unknown => 205,
                });
            }
        }
        let text = format!(
            "image: {image}\nresolution: {}\norigin: [{}, {}, 0.0]\nnegate: 0\noccupied_thresh: 0.65\nfree_thresh: 0.196\n",
            self.resolution, self.origin[0], self.origin[1]
        );
        (text, bytes)
    }

    /// Writes the map as a `P5` PGM and its YAML beside it (`<stem>.pgm` next to `yaml`;
    /// [`encode`](Self::encode)).
    pub fn save(&self, yaml: &Path) -> Result<(), MapError> {
        let pgm = yaml.with_extension("pgm");
        let name = pgm
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_default();
        let (text, bytes) = self.encode(&name);
        let io = |path: &Path| {
            let path = path.to_path_buf();
            move |source| MapError::Io { path, source }
        };
        std::fs::write(&pgm, bytes).map_err(io(&pgm))?;
        std::fs::write(yaml, text).map_err(io(yaml))
    }
}

/// The checked YAML fields.
struct Thresholds {
    resolution: f64,
    origin: [f64; 2],
    occupied: f64,
    free: f64,
    negate: bool,
}

impl Thresholds {
    fn check(y: &MapYaml, path: &Path) -> Result<Self, MapError> {
        let field = |field, expected, got: String| MapError::Field {
            path: path.to_path_buf(),
            field,
            expected,
            got,
        };
        if !(y.resolution.is_finite() && y.resolution > 0.0) {
            return Err(field(
                "resolution",
                "a finite number > 0 (metres per cell)",
                y.resolution.to_string(),
            ));
        }
        let origin = match y.origin.as_slice() {
            &[x, yy, yaw] if x.is_finite() && yy.is_finite() && yaw.is_finite() => {
                if yaw.abs() > 1e-9 {
                    return Err(field(
                        "origin",
                        "a yaw of 0 (rotated maps are not supported)",
                        format!("{yaw}"),
                    ));
                }
                [x, yy]
            }
            _ => {
                return Err(field(
                    "origin",
                    "three finite numbers [x m, y m, yaw rad]",
                    format!("{:?}", y.origin),
                ));
            }
        };
        let prob = |name, v: f64| {
            if (0.0..=1.0).contains(&v) {
                Ok(v)
            } else {
                Err(field(name, "a probability in [0, 1]", v.to_string()))
            }
        };
        let occupied = prob("occupied_thresh", y.occupied_thresh)?;
        let free = prob("free_thresh", y.free_thresh)?;
        if free > occupied {
            return Err(field(
                "free_thresh",
                "at most occupied_thresh",
                free.to_string(),
            ));
        }
        let negate = match y.negate {
            Negate::Int(0) | Negate::Bool(false) | Negate::Absent => false,
            Negate::Int(1) | Negate::Bool(true) => true,
            Negate::Int(n) => return Err(field("negate", "0 or 1", n.to_string())),
        };
        if let Some(m) = &y.mode
            && m != "trinary"
        {
            return Err(field(
                "mode",
                "trinary (the only mode supported)",
                m.clone(),
            ));
        }
        Ok(Self {
            resolution: y.resolution,
            origin,
            occupied,
            free,
            negate,
        })
    }
}

/// The YAML text of the file `yaml`, parsed.
fn parse_yaml(text: &str, yaml: &Path) -> Result<MapYaml, MapError> {
    serde_norway::from_str(text).map_err(|e| MapError::Yaml {
        path: yaml.to_path_buf(),
        what: e.to_string(),
    })
}

/// The image file a map's YAML names (relative to the YAML's folder).
fn image_of(y: &MapYaml, yaml: &Path) -> PathBuf {
    let p = Path::new(&y.image);
    if p.is_absolute() {
        p.to_path_buf()
    } else {
        yaml.parent().unwrap_or(Path::new(".")).join(p)
    }
}

/// Largest map YAML or image read \[bytes\]: an image of [`MAX_CELLS`] 16-bit pixels and
/// its header.
const MAX_MAP_FILE_BYTES: u64 = 2 * MAX_CELLS as u64 + (1 << 20);

/// Reads a regular file of at most [`MAX_MAP_FILE_BYTES`] (a FIFO or a device is refused
/// before it is opened for reading).
fn read_regular(path: &Path) -> Result<Vec<u8>, MapError> {
    let io = |source| MapError::Io {
        path: path.to_path_buf(),
        source,
    };
    let meta = std::fs::metadata(path).map_err(io)?;
    if !meta.is_file() {
        return Err(io(std::io::Error::new(
            std::io::ErrorKind::InvalidInput,
            if meta.is_dir() {
                "a folder, not a regular file"
            } else {
                "not a regular file (a FIFO, socket or device)"
            },
        )));
    }
    if meta.len() > MAX_MAP_FILE_BYTES {
        return Err(io(std::io::Error::new(
            std::io::ErrorKind::InvalidInput,
            format!(
                "{} bytes, more than a map of {MAX_CELLS} cells needs",
                meta.len()
            ),
        )));
    }
    let mut bytes = Vec::new();
    std::io::Read::read_to_end(
        &mut std::io::Read::take(
            std::fs::File::open(path).map_err(io)?,
            MAX_MAP_FILE_BYTES + 1,
        ),
        &mut bytes,
    )
    .map_err(io)?;
    Ok(bytes)
}

/// A decoded PGM image, pixels scaled to 0..=255, row 0 at the top.
#[derive(Debug, Clone, PartialEq)]
pub struct Pgm {
    /// Columns.
    pub width: usize,
    /// Rows.
    pub height: usize,
    /// `pixels[row * width + col]`, 0..=255.
    pub pixels: Vec<u8>,
}

impl Pgm {
    /// Decodes a `P5` (binary) or `P2` (ASCII) PGM with `maxval` up to 65535 (`#` comments
    /// allowed in the header). Refuses truncated data, zero sizes and maps over [`MAX_CELLS`].
    pub fn parse(bytes: &[u8]) -> Result<Self, String> {
        let mut pos = 0usize;
        let magic = header_token(bytes, &mut pos).ok_or("empty file")?;
        let binary = match magic.as_slice() {
            b"P5" => true,
            b"P2" => false,
            other => {
                return Err(format!(
                    "magic `{}` is not P5 or P2",
                    String::from_utf8_lossy(other)
                ));
            }
        };
        let number = |what: &str, pos: &mut usize| -> Result<usize, String> {
            let t = header_token(bytes, pos).ok_or(format!("the header ends before {what}"))?;
            std::str::from_utf8(&t)
                .ok()
                .and_then(|s| s.parse::<usize>().ok())
                .ok_or(format!(
                    "{what} `{}` is not a number",
                    String::from_utf8_lossy(&t)
                ))
        };
        let width = number("the width", &mut pos)?;
        let height = number("the height", &mut pos)?;
        let maxval = number("the maximum value", &mut pos)?;
        if width == 0 || height == 0 {
            return Err(format!("size {width} x {height} is empty"));
        }
        if width.saturating_mul(height) > MAX_CELLS {
            return Err(format!("size {width} x {height} exceeds {MAX_CELLS} cells"));
        }
        if maxval == 0 || maxval > 65535 {
            return Err(format!("maximum value {maxval} is not in 1..=65535"));
        }
        let n = width * height;
        let scale = |v: usize| -> Result<u8, String> {
            if v > maxval {
                Err(format!("pixel value {v} exceeds the maximum {maxval}"))
            } else {
                Ok(((v * 255 + maxval / 2) / maxval) as u8)
            }
        };
        let mut pixels = Vec::with_capacity(n);
        if binary {
            // Exactly one whitespace byte separates the header from the data.
            pos += 1;
            let bpp = if maxval > 255 { 2 } else { 1 };
            let data = bytes.get(pos..).unwrap_or(&[]);
            if data.len() < n * bpp {
                return Err(format!(
                    "truncated: {} x {} pixels need {} data bytes, the file has {}",
                    width,
                    height,
                    n * bpp,
                    data.len()
                ));
            }
            if data.len() > n * bpp {
                // map_server reads one image; more data means the header's size is wrong
                return Err(format!(
                    "{} bytes after the {} x {} pixels: the header's size does not match the data",
                    data.len() - n * bpp,
                    width,
                    height
                ));
            }
            for i in 0..n {
                let v = if bpp == 2 {
                    (data[2 * i] as usize) << 8 | data[2 * i + 1] as usize
                } else {
                    data[i] as usize
                };
                pixels.push(scale(v)?);
            }
        } else {
            for i in 0..n {
                let v = number("a pixel", &mut pos)
                    .map_err(|e| format!("truncated or damaged at pixel {i} of {n}: {e}"))?;
                pixels.push(scale(v)?);
            }
        }
        Ok(Self {
            width,
            height,
            pixels,
        })
    }
}

/// The next whitespace-separated token of a PNM header, skipping `#` comments.
fn header_token(bytes: &[u8], pos: &mut usize) -> Option<Vec<u8>> {
    loop {
        while *pos < bytes.len() && bytes[*pos].is_ascii_whitespace() {
            *pos += 1;
        }
        if *pos < bytes.len() && bytes[*pos] == b'#' {
            while *pos < bytes.len() && bytes[*pos] != b'\n' {
                *pos += 1;
            }
            continue;
        }
        break;
    }
    let start = *pos;
    while *pos < bytes.len() && !bytes[*pos].is_ascii_whitespace() && bytes[*pos] != b'#' {
        *pos += 1;
    }
    (*pos > start).then(|| bytes[start..*pos].to_vec())
}

/// Euclidean distance \[m\] from every cell centre of `map` to the nearest centre of a cell
/// for which `obstacle` holds, indexed like [`OccupancyMap::cells`] (`ix * height + iy`);
/// `f64::INFINITY` everywhere when there is no obstacle.
pub fn distance_transform(map: &OccupancyMap, obstacle: impl Fn(Occupancy) -> bool) -> Vec<f64> {
    let (w, h) = (map.width, map.height);
    const INF: f64 = 1e30;
    // Pass 1: along y (contiguous) for each column x.
    let mut g = vec![0.0f64; w * h];
    let mut f = vec![0.0f64; w.max(h)];
    let mut out = vec![0.0f64; w.max(h)];
    let (mut v, mut z) = (vec![0usize; w.max(h)], vec![0.0f64; w.max(h) + 1]);
    for ix in 0..w {
        for (fv, &c) in f.iter_mut().zip(&map.cells[ix * h..ix * h + h]) {
            *fv = if obstacle(c) { 0.0 } else { INF };
        }
        dt_1d(&f[..h], &mut out[..h], &mut v, &mut z);
        g[ix * h..ix * h + h].copy_from_slice(&out[..h]);
    }
    // Pass 2: along x for each row y.
    let mut d = vec![0.0f64; w * h];
    for iy in 0..h {
        for ix in 0..w {
            f[ix] = g[ix * h + iy];
        }
        dt_1d(&f[..w], &mut out[..w], &mut v, &mut z);
        for ix in 0..w {
            d[ix * h + iy] = out[ix];
        }
    }
    let r = map.resolution;
    d.into_iter()
        .map(|s| {
            if s >= INF / 2.0 {
                f64::INFINITY
            } else {
                s.sqrt() * r
            }
        })
        .collect()
}

/// Squared-distance transform of a 1-D sampled function (Felzenszwalb & Huttenlocher 2012):
/// `out[q] = min_p (q − p)² + f[p]`.
fn dt_1d(f: &[f64], out: &mut [f64], v: &mut [usize], z: &mut [f64]) {
    let n = f.len();
    let mut k = 0usize;
    v[0] = 0;
    z[0] = f64::NEG_INFINITY;
    z[1] = f64::INFINITY;
    for q in 1..n {
        let mut s;
        loop {
            let p = v[k];
            s = ((f[q] + (q * q) as f64) - (f[p] + (p * p) as f64)) / (2.0 * (q - p) as f64);
            // z[0] = −∞, so k never goes below 0.
            if s <= z[k] {
                k -= 1;
            } else {
                break;
            }
        }
        k += 1;
        v[k] = q;
        z[k] = s;
        z[k + 1] = f64::INFINITY;
    }
    k = 0;
    for (q, o) in out.iter_mut().enumerate() {
        while z[k + 1] < q as f64 {
            k += 1;
        }
        let p = v[k];
        let d = q as f64 - p as f64;
        *o = d * d + f[p];
    }
}

#[cfg(test)]
mod tests;
