//! Orthoimages in and out: GeoTIFF (8-bit RGB or RGBA, striped or tiled, TIFF or BigTIFF,
//! uncompressed, LZW, Deflate or JPEG) with its georeference — ModelPixelScale + ModelTiepoint,
//! or ModelTransformation; the projected CRS's EPSG code from the GeoKeys — and a TIFF, PNG or
//! JPEG with a world file (`.tfw`, `.pgw`, `.jgw`, `.wld`) beside it. A TIFF is read band by
//! band ([`OrthoReader`]), decoding only the strips or tiles a band crosses. Written: an RGB
//! GeoTIFF (LZW) of a north-up image.
//!
//! [`GeoTransform`] maps image positions to world metres: column c, row r (sub-pixel, (0, 0)
//! the top-left corner of the first pixel) is at (x0 + c·dx, y0 + r·dy); north-up images have
//! dy < 0. Rotated or sheared georeferences are refused.

use std::path::{Path, PathBuf};

use tiff::ColorType;
use tiff::decoder::{Decoder, DecodingResult, Limits};
use tiff::tags::Tag;

mod write;

pub use write::write_geotiff;

/// Where an image's pixels are on the ground.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct GeoTransform {
    /// World x of the image's top-left corner (m).
    pub x0: f64,
    /// World y of the image's top-left corner (m).
    pub y0: f64,
    /// Metres per column (> 0).
    pub dx: f64,
    /// Metres per row (< 0 for a north-up image).
    pub dy: f64,
}

impl GeoTransform {
    /// A north-up transform with square pixels of `gsd` m whose top-left corner is at
    /// (`x0`, `y0`).
    pub fn north_up(x0: f64, y0: f64, gsd: f64) -> Self {
        Self {
            x0,
            y0,
            dx: gsd,
            dy: -gsd,
        }
    }

    /// The world position of image position (column, row).
    pub fn world(&self, col: f64, row: f64) -> [f64; 2] {
        [self.x0 + col * self.dx, self.y0 + row * self.dy]
    }

    /// The ground sampling distance (m per pixel; the mean of the two axes).
    pub fn gsd(&self) -> f64 {
        0.5 * (self.dx.abs() + self.dy.abs())
    }

    fn check(&self, path: &Path) -> Result<(), OrthoIoError> {
        let ok = [self.x0, self.y0, self.dx, self.dy]
            .iter()
            .all(|v| v.is_finite())
            && self.dx > 0.0
            && self.dy != 0.0;
        if ok {
            Ok(())
        } else {
            Err(OrthoIoError::Georeference {
                path: path.to_path_buf(),
                message: format!("its pixel size or origin is not usable: {self:?}"),
            })
        }
    }
}

/// An orthoimage: 8-bit RGB pixels and where they are.
#[derive(Debug, Clone)]
pub struct Orthoimage {
    /// Width (px).
    pub width: usize,
    /// Height (px).
    pub height: usize,
    /// RGB, row-major, 3 bytes a pixel.
    pub pixels: Vec<u8>,
    /// The georeference.
    pub transform: GeoTransform,
    /// The projected CRS (EPSG code), if the file names one.
    pub epsg: Option<u16>,
}

/// Errors reading or writing orthoimages: each names the file and what is wrong with it.
#[derive(Debug, thiserror::Error)]
pub enum OrthoIoError {
    /// The file cannot be read or written.
    #[error("cannot {action} {}: {source}", path.display())]
    Io {
        /// Read or write.
        action: &'static str,
        /// The file.
        path: PathBuf,
        /// Why.
        source: std::io::Error,
    },
    /// Not a readable TIFF (truncated, corrupt, or a codec that is not built in).
    #[error("{} is not a readable TIFF: {message}", path.display())]
    Tiff {
        /// The file.
        path: PathBuf,
        /// What the decoder said.
        message: String,
    },
    /// Not a readable PNG or JPEG.
    #[error("{} is not a readable PNG or JPEG: {message}", path.display())]
    Image {
        /// The file.
        path: PathBuf,
        /// What the decoder said.
        message: String,
    },
    /// A TIFF whose pixels are not 8-bit RGB or RGBA.
    #[error(
        "{} holds {what} pixels; APS reads 8-bit RGB or RGBA orthoimages (convert it, e.g. `gdal_translate -ot Byte -b 1 -b 2 -b 3`)",
        path.display()
    )]
    Pixels {
        /// The file.
        path: PathBuf,
        /// What it holds.
        what: String,
    },
    /// No georeference, and none given.
    #[error(
        "{} has no georeference (no ModelPixelScale + ModelTiepoint or ModelTransformation tags, and no world file beside it): give --gsd and --origin, or add a .tfw world file",
        path.display()
    )]
    NoGeoreference {
        /// The file.
        path: PathBuf,
    },
    /// A georeference APS cannot use.
    #[error("the georeference of {} is not usable: {message}", path.display())]
    Georeference {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        message: String,
    },
    /// Too large to decode whole.
    #[error(
        "{} is {width} × {height} px, more than APS decodes at once (400 Mpx): `aps map` reads a TIFF of any size band by band, a PNG or JPEG must be cut into parts (or converted to a tiled GeoTIFF)",
        path.display()
    )]
    TooLarge {
        /// The file.
        path: PathBuf,
        /// Width (px).
        width: u32,
        /// Height (px).
        height: u32,
    },
}

/// The largest image decoded at once (pixels).
pub const MAX_PIXELS: u64 = 400_000_000;

/// GeoKey ids used here.
const GT_MODEL_TYPE: u16 = 1024;
const GT_RASTER_TYPE: u16 = 1025;
const PROJECTED_CS_TYPE: u16 = 3072;
const PROJ_LINEAR_UNITS: u16 = 3076;

/// Reads an orthoimage whole: a GeoTIFF, or a TIFF with a world file (`.tfw`) beside it;
/// `fallback` is the georeference to use when the file has none (e.g. from `--gsd` and
/// `--origin`). For an image larger than memory, use [`OrthoReader`] band by band.
pub fn read_geotiff(
    path: &Path,
    fallback: Option<GeoTransform>,
) -> Result<Orthoimage, OrthoIoError> {
    let mut r = OrthoReader::open(path, fallback)?;
    if (r.width as u64) * (r.height as u64) > MAX_PIXELS {
        return Err(OrthoIoError::TooLarge {
            path: path.to_path_buf(),
            width: r.width as u32,
            height: r.height as u32,
        });
    }
    let mut pixels = Vec::new();
    r.read_rows(0, r.height, &mut pixels)?;
    Ok(Orthoimage {
        width: r.width,
        height: r.height,
        pixels,
        transform: r.transform,
        epsg: r.epsg,
    })
}

/// How a TIFF's pixels are cut into chunks.
#[derive(Debug, Clone, Copy)]
enum Chunks {
    /// Full-width strips of `rows` rows.
    Strips { rows: u32 },
    /// Tiles of `width × height` px, `across` to a row of tiles.
    Tiles {
        width: u32,
        height: u32,
        across: u32,
    },
}

/// An orthoimage file opened for reading band by band: its size and georeference are known at
/// once, and [`Self::read_rows`] decodes only the strips or tiles that a band of rows crosses —
/// so an image larger than memory is processed in bounded memory (a band, plus one chunk).
pub struct OrthoReader {
    path: PathBuf,
    source: Source,
    /// Width (px).
    pub width: usize,
    /// Height (px).
    pub height: usize,
    /// The georeference.
    pub transform: GeoTransform,
    /// The projected CRS (EPSG code), if the file names one.
    pub epsg: Option<u16>,
}

/// Where an [`OrthoReader`]'s pixels come from.
enum Source {
    /// A TIFF, decoded chunk by chunk.
    Tiff {
        decoder: Box<Decoder<std::io::BufReader<std::fs::File>>>,
        channels: usize,
        chunks: Chunks,
    },
    /// A PNG or JPEG, decoded whole (RGB).
    Decoded(Vec<u8>),
}

impl std::fmt::Debug for OrthoReader {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("OrthoReader")
            .field("path", &self.path)
            .field("width", &self.width)
            .field("height", &self.height)
            .field(
                "chunks",
                &match &self.source {
                    Source::Tiff { chunks, .. } => Some(*chunks),
                    Source::Decoded(_) => None,
                },
            )
            .finish()
    }
}

/// The largest strip or tile decoded at once (bytes): a TIFF stored as one strip of a huge
/// image cannot be read in bounded memory.
pub const MAX_CHUNK_BYTES: usize = 1 << 30;

impl OrthoReader {
    /// Opens `path` — a (Geo)TIFF, or a PNG or JPEG with a world file beside it (`.pgw`,
    /// `.jgw`, `.wld`, …) — reading its header and georeference; a TIFF's pixels are decoded
    /// later, band by band, a PNG's or JPEG's now (those formats cannot be read in parts).
    /// `fallback` is the georeference of an image that has none.
    pub fn open(path: &Path, fallback: Option<GeoTransform>) -> Result<Self, OrthoIoError> {
        let mut magic = [0u8; 4];
        {
            use std::io::Read;
            let mut f = std::fs::File::open(path).map_err(|source| OrthoIoError::Io {
                action: "read",
                path: path.to_path_buf(),
                source,
            })?;
            let mut n = 0;
            while n < 4 {
                match f.read(&mut magic[n..]) {
                    Ok(0) => break,
                    Ok(k) => n += k,
                    Err(source) => {
                        return Err(OrthoIoError::Io {
                            action: "read",
                            path: path.to_path_buf(),
                            source,
                        });
                    }
                }
            }
        }
        match magic {
            [0x89, b'P', b'N', b'G'] | [0xFF, 0xD8, 0xFF, _] => Self::open_decoded(path, fallback),
            _ => Self::open_tiff(path, fallback),
        }
    }

    /// A PNG or JPEG, decoded whole, georeferenced by its world file (or `fallback`).
    fn open_decoded(path: &Path, fallback: Option<GeoTransform>) -> Result<Self, OrthoIoError> {
        let bad = |message: String| OrthoIoError::Image {
            path: path.to_path_buf(),
            message,
        };
        let reader = image::ImageReader::open(path)
            .map_err(|source| OrthoIoError::Io {
                action: "read",
                path: path.to_path_buf(),
                source,
            })?
            .with_guessed_format()
            .map_err(|source| OrthoIoError::Io {
                action: "read",
                path: path.to_path_buf(),
                source,
            })?;
        let (w, h) = reader.into_dimensions().map_err(|e| bad(e.to_string()))?;
        if u64::from(w) * u64::from(h) > MAX_PIXELS {
            return Err(OrthoIoError::TooLarge {
                path: path.to_path_buf(),
                width: w,
                height: h,
            });
        }
        let mut reader = image::ImageReader::open(path)
            .and_then(|r| r.with_guessed_format())
            .map_err(|source| OrthoIoError::Io {
                action: "read",
                path: path.to_path_buf(),
                source,
            })?;
        let mut limits = image::Limits::default();
        limits.max_alloc = Some(MAX_PIXELS * 4);
        reader.limits(limits);
        let img = reader.decode().map_err(|e| bad(e.to_string()))?;
        use image::ColorType as C;
        match img.color() {
            C::Rgb8 | C::Rgba8 => {}
            C::L8 | C::La8 | C::L16 | C::La16 => {
                return Err(OrthoIoError::Pixels {
                    path: path.to_path_buf(),
                    what: "single-band (grey)".into(),
                });
            }
            other => {
                return Err(OrthoIoError::Pixels {
                    path: path.to_path_buf(),
                    what: format!("{other:?}"),
                });
            }
        }
        let rgb = img.into_rgb8();
        let transform = match world_file_of(path)? {
            Some(t) => t,
            None => fallback.ok_or_else(|| OrthoIoError::NoGeoreference {
                path: path.to_path_buf(),
            })?,
        };
        transform.check(path)?;
        Ok(Self {
            path: path.to_path_buf(),
            width: rgb.width() as usize,
            height: rgb.height() as usize,
            source: Source::Decoded(rgb.into_raw()),
            transform,
            epsg: None,
        })
    }

    /// A (Geo)TIFF: its header now, its pixels chunk by chunk.
    fn open_tiff(path: &Path, fallback: Option<GeoTransform>) -> Result<Self, OrthoIoError> {
        let tiff_err = |e: tiff::TiffError| OrthoIoError::Tiff {
            path: path.to_path_buf(),
            message: e.to_string(),
        };
        let file = std::fs::File::open(path).map_err(|source| OrthoIoError::Io {
            action: "read",
            path: path.to_path_buf(),
            source,
        })?;
        let mut limits = Limits::default();
        limits.decoding_buffer_size = MAX_CHUNK_BYTES;
        let mut d = Decoder::new(std::io::BufReader::new(file))
            .map_err(tiff_err)?
            .with_limits(limits);
        let (width, height) = d.dimensions().map_err(tiff_err)?;
        let pixels = |what: String| OrthoIoError::Pixels {
            path: path.to_path_buf(),
            what,
        };
        let channels = match d.colortype().map_err(tiff_err)? {
            ColorType::RGB(8) => 3,
            ColorType::RGBA(8) => 4,
            ColorType::RGB(b) | ColorType::RGBA(b) => return Err(pixels(format!("{b}-bit RGB"))),
            ColorType::Gray(b) | ColorType::GrayA(b) => {
                return Err(pixels(format!("single-band (grey, {b}-bit)")));
            }
            ColorType::Palette(_) => return Err(pixels("palette (indexed colour)".into())),
            other => return Err(pixels(format!("{other:?}"))),
        };
        let planar = d
            .find_tag_unsigned::<u16>(Tag::PlanarConfiguration)
            .ok()
            .flatten()
            .unwrap_or(1);
        if planar != 1 {
            return Err(pixels(
                "band-separate (planar) RGB; rewrite it pixel-interleaved, e.g. `gdal_translate -co INTERLEAVE=PIXEL`".into(),
            ));
        }
        let tag = |d: &mut Decoder<_>, t| d.find_tag_unsigned::<u32>(t).ok().flatten();
        let chunks = match d.get_chunk_type() {
            tiff::decoder::ChunkType::Strip => Chunks::Strips {
                rows: tag(&mut d, Tag::RowsPerStrip)
                    .unwrap_or(height)
                    .clamp(1, height.max(1)),
            },
            tiff::decoder::ChunkType::Tile => {
                let (Some(tw), Some(th)) =
                    (tag(&mut d, Tag::TileWidth), tag(&mut d, Tag::TileLength))
                else {
                    return Err(OrthoIoError::Tiff {
                        path: path.to_path_buf(),
                        message: "a tiled TIFF without TileWidth and TileLength".into(),
                    });
                };
                if tw == 0 || th == 0 {
                    return Err(OrthoIoError::Tiff {
                        path: path.to_path_buf(),
                        message: format!("tiles of {tw} × {th} px"),
                    });
                }
                Chunks::Tiles {
                    width: tw,
                    height: th,
                    across: width.div_ceil(tw),
                }
            }
        };
        let transform = match georeference(&mut d, path)? {
            Some(t) => t,
            None => match world_file_of(path)? {
                Some(t) => t,
                None => fallback.ok_or_else(|| OrthoIoError::NoGeoreference {
                    path: path.to_path_buf(),
                })?,
            },
        };
        transform.check(path)?;
        let epsg = d
            .find_tag_unsigned_vec::<u16>(Tag::GeoKeyDirectoryTag)
            .ok()
            .flatten()
            .and_then(|keys| {
                keys.get(4..)?
                    .chunks_exact(4)
                    .find(|k| k[0] == PROJECTED_CS_TYPE && k[1] == 0 && k[3] != 32767)
                    .map(|k| k[3])
            });
        Ok(Self {
            path: path.to_path_buf(),
            source: Source::Tiff {
                decoder: Box::new(d),
                channels,
                chunks,
            },
            width: width as usize,
            height: height as usize,
            transform,
            epsg,
        })
    }

    /// The file.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Rows `y0 .. y0 + rows` as RGB (`width × rows × 3` bytes into `out`, which is resized),
    /// decoding only the chunks they cross.
    pub fn read_rows(
        &mut self,
        y0: usize,
        rows: usize,
        out: &mut Vec<u8>,
    ) -> Result<(), OrthoIoError> {
        let y1 = y0
            .checked_add(rows)
            .filter(|&y1| y1 <= self.height)
            .ok_or_else(|| OrthoIoError::Tiff {
                path: self.path.clone(),
                message: format!(
                    "rows {y0}..{} asked of an image of {} rows",
                    y0.saturating_add(rows),
                    self.height
                ),
            })?;
        let w = self.width;
        let len =
            w.checked_mul(rows)
                .and_then(|n| n.checked_mul(3))
                .ok_or(OrthoIoError::TooLarge {
                    path: self.path.clone(),
                    width: w as u32,
                    height: rows as u32,
                })?;
        out.clear();
        out.resize(len, 0);
        if rows == 0 {
            return Ok(());
        }
        let (decoder, channels, chunks) = match &mut self.source {
            Source::Decoded(rgb) => {
                out.copy_from_slice(&rgb[y0 * w * 3..y1 * w * 3]);
                return Ok(());
            }
            Source::Tiff {
                decoder,
                channels,
                chunks,
            } => (decoder, *channels, *chunks),
        };
        let height = self.height;
        let path = &self.path;
        match chunks {
            Chunks::Strips { rows: per } => {
                let per = per as usize;
                for strip in y0 / per..=(y1 - 1) / per {
                    let top = strip * per;
                    let n = per.min(height - top);
                    let data = chunk(decoder, path, strip, w, n, channels)?;
                    // Rows of the strip inside the band.
                    let (a, b) = (top.max(y0), (top + n).min(y1));
                    for y in a..b {
                        let src = &data[(y - top) * w * channels..][..w * channels];
                        let dst = &mut out[(y - y0) * w * 3..][..w * 3];
                        copy_rgb(src, dst, channels);
                    }
                }
            }
            Chunks::Tiles {
                width: tw,
                height: th,
                across,
            } => {
                let (tw, th) = (tw as usize, th as usize);
                for ty in y0 / th..=(y1 - 1) / th {
                    for tx in 0..across as usize {
                        let (left, top) = (tx * tw, ty * th);
                        let (cw, ch) = (tw.min(w - left), th.min(height - top));
                        let index = ty * across as usize + tx;
                        let data = chunk(decoder, path, index, cw, ch, channels)?;
                        let (a, b) = (top.max(y0), (top + ch).min(y1));
                        for y in a..b {
                            let src = &data[(y - top) * cw * channels..][..cw * channels];
                            let dst = &mut out[((y - y0) * w + left) * 3..][..cw * 3];
                            copy_rgb(src, dst, channels);
                        }
                    }
                }
            }
        }
        Ok(())
    }
}

/// Chunk `index` of a TIFF, which holds `cols × rows` pixels of `channels` bytes, decoded.
fn chunk(
    decoder: &mut Decoder<std::io::BufReader<std::fs::File>>,
    path: &Path,
    index: usize,
    cols: usize,
    rows: usize,
    channels: usize,
) -> Result<Vec<u8>, OrthoIoError> {
    {
        let index = u32::try_from(index).map_err(|_| OrthoIoError::Tiff {
            path: path.to_path_buf(),
            message: format!("chunk {index} is beyond the TIFF's range"),
        })?;
        let data = match decoder.read_chunk(index) {
            Ok(DecodingResult::U8(v)) => v,
            Ok(_) => {
                return Err(OrthoIoError::Pixels {
                    path: path.to_path_buf(),
                    what: "non-8-bit".into(),
                });
            }
            Err(e) => {
                return Err(OrthoIoError::Tiff {
                    path: path.to_path_buf(),
                    message: format!("chunk {index}: {e}"),
                });
            }
        };
        if data.len() < cols * rows * channels {
            return Err(OrthoIoError::Tiff {
                path: path.to_path_buf(),
                message: format!(
                    "chunk {index} holds {} bytes, not the {cols} × {rows} × {channels} its layout says",
                    data.len(),
                ),
            });
        }
        Ok(data)
    }
}

/// RGB or RGBA pixels `src` into RGB `dst`.
fn copy_rgb(src: &[u8], dst: &mut [u8], channels: usize) {
    if channels == 3 {
        dst.copy_from_slice(src);
    } else {
        for (d, s) in dst.chunks_exact_mut(3).zip(src.chunks_exact(channels)) {
            d.copy_from_slice(&s[..3]);
        }
    }
}

/// The GeoTIFF tags' georeference, if any.
fn georeference<R: std::io::Read + std::io::Seek>(
    d: &mut Decoder<R>,
    path: &Path,
) -> Result<Option<GeoTransform>, OrthoIoError> {
    let vec = |d: &mut Decoder<R>, tag| -> Option<Vec<f64>> {
        d.find_tag(tag).ok().flatten()?.into_f64_vec().ok()
    };
    let bad = |message: String| OrthoIoError::Georeference {
        path: path.to_path_buf(),
        message,
    };
    if let Some(m) = vec(d, Tag::ModelTransformationTag) {
        if m.len() != 16 {
            return Err(bad(format!(
                "ModelTransformation has {} values, not 16",
                m.len()
            )));
        }
        if m[1] != 0.0 || m[4] != 0.0 {
            return Err(bad(
                "it is rotated or sheared (APS reads north-up images)".into()
            ));
        }
        return Ok(Some(GeoTransform {
            x0: m[3],
            y0: m[7],
            dx: m[0],
            dy: m[5],
        }));
    }
    let (Some(scale), Some(tie)) = (
        vec(d, Tag::ModelPixelScaleTag),
        vec(d, Tag::ModelTiepointTag),
    ) else {
        return Ok(None);
    };
    if scale.len() < 2 || tie.len() < 6 {
        return Err(bad(format!(
            "ModelPixelScale has {} values and ModelTiepoint {} (need 3 and 6)",
            scale.len(),
            tie.len()
        )));
    }
    let (sx, sy) = (scale[0], scale[1]);
    Ok(Some(GeoTransform {
        x0: tie[3] - tie[0] * sx,
        y0: tie[4] + tie[1] * sy,
        dx: sx,
        dy: -sy,
    }))
}

/// The world file beside `image`, if one exists: by the usual rule, the image's extension's
/// first and last letters and a `w` (`.tfw` for `.tif`, `.pgw` for `.png`, `.jgw` for `.jpg`),
/// or its whole extension and a `w` (`.tifw`, `.pngw`, `.jpegw`), or `.wld` — in lower or upper
/// case.
fn world_file_of(image: &Path) -> Result<Option<GeoTransform>, OrthoIoError> {
    let ext = image
        .extension()
        .and_then(|e| e.to_str())
        .unwrap_or("")
        .to_ascii_lowercase();
    let mut names = Vec::new();
    if let (Some(a), Some(b)) = (ext.chars().next(), ext.chars().last()) {
        names.push(format!("{a}{b}w"));
        names.push(format!("{ext}w"));
    }
    names.push("wld".into());
    for name in names {
        for n in [name.clone(), name.to_ascii_uppercase()] {
            let p = image.with_extension(n);
            if p.is_file() {
                return read_world_file(&p).map(Some);
            }
        }
    }
    Ok(None)
}

/// Reads a world file: six numbers, one a line — A (x size), D, B (rotation terms, which must be
/// 0), E (y size, negative), C, F (the centre of the top-left pixel).
pub fn read_world_file(path: &Path) -> Result<GeoTransform, OrthoIoError> {
    let text = std::fs::read_to_string(path).map_err(|source| OrthoIoError::Io {
        action: "read",
        path: path.to_path_buf(),
        source,
    })?;
    parse_world_file(&text, path)
}

/// Parses the text of a world file (see [`read_world_file`]); `path` names it in errors.
pub fn parse_world_file(text: &str, path: &Path) -> Result<GeoTransform, OrthoIoError> {
    let bad = |message: String| OrthoIoError::Georeference {
        path: path.to_path_buf(),
        message,
    };
    let v: Vec<f64> = text
        .split_whitespace()
        .map(|t| {
            t.parse::<f64>()
                .map_err(|_| bad(format!("`{t}` is not a number")))
        })
        .collect::<Result<_, _>>()?;
    if v.len() != 6 {
        return Err(bad(format!(
            "a world file has 6 numbers, this one {}",
            v.len()
        )));
    }
    if v[1] != 0.0 || v[2] != 0.0 {
        return Err(bad("it is rotated (APS reads north-up images)".into()));
    }
    let t = GeoTransform {
        x0: v[4] - 0.5 * v[0],
        y0: v[5] - 0.5 * v[3],
        dx: v[0],
        dy: v[3],
    };
    t.check(path)?;
    Ok(t)
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests;
