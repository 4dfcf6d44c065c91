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
use tiff::encoder::{Compression, TiffEncoder, colortype};
use tiff::tags::Tag;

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

/// Writes an RGB GeoTIFF (LZW) of `width × height` pixels with `transform` (north-up) and, if
/// given, its projected CRS's EPSG code (otherwise a user-defined CRS in metres: the mission's
/// local east/north frame).
pub fn write_geotiff(
    path: &Path,
    width: usize,
    height: usize,
    rgb: &[u8],
    transform: &GeoTransform,
    epsg: Option<u16>,
) -> Result<(), OrthoIoError> {
    transform.check(path)?;
    let tiff_err = |e: tiff::TiffError| OrthoIoError::Tiff {
        path: path.to_path_buf(),
        message: e.to_string(),
    };
    if rgb.len() != width * height * 3 || transform.dy >= 0.0 {
        return Err(OrthoIoError::Georeference {
            path: path.to_path_buf(),
            message: format!(
                "{} bytes for {width} × {height} RGB, dy = {} (a north-up image needs dy < 0)",
                rgb.len(),
                transform.dy
            ),
        });
    }
    let (w, h) = (
        u32::try_from(width).map_err(|_| OrthoIoError::TooLarge {
            path: path.to_path_buf(),
            width: u32::MAX,
            height: 0,
        })?,
        u32::try_from(height).map_err(|_| OrthoIoError::TooLarge {
            path: path.to_path_buf(),
            width: 0,
            height: u32::MAX,
        })?,
    );
    let io = |source| OrthoIoError::Io {
        action: "write",
        path: path.to_path_buf(),
        source,
    };
    let file = std::fs::File::create(path).map_err(io)?;
    let mut enc = TiffEncoder::new(std::io::BufWriter::new(file))
        .map_err(tiff_err)?
        .with_compression(Compression::Lzw);
    let mut img = enc.new_image::<colortype::RGB8>(w, h).map_err(tiff_err)?;
    let scale = [transform.dx, -transform.dy, 0.0];
    let tie = [0.0, 0.0, 0.0, transform.x0, transform.y0, 0.0];
    let crs = epsg.unwrap_or(32767);
    // Header (version 1.1.0, 4 keys), then the keys: projected, pixel is area, the CRS, metres.
    let keys: [u16; 20] = [
        1,
        1,
        0,
        4,
        GT_MODEL_TYPE,
        0,
        1,
        1,
        GT_RASTER_TYPE,
        0,
        1,
        1,
        PROJECTED_CS_TYPE,
        0,
        1,
        crs,
        PROJ_LINEAR_UNITS,
        0,
        1,
        9001,
    ];
    let e = img.encoder();
    e.write_tag(Tag::ModelPixelScaleTag, &scale[..])
        .map_err(tiff_err)?;
    e.write_tag(Tag::ModelTiepointTag, &tie[..])
        .map_err(tiff_err)?;
    e.write_tag(Tag::GeoKeyDirectoryTag, &keys[..])
        .map_err(tiff_err)?;
    img.write_data(rgb).map_err(tiff_err)?;
    Ok(())
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    fn image() -> (usize, usize, Vec<u8>) {
        let (w, h) = (37, 23);
        let px = (0..w * h * 3).map(|i| (i * 7 % 251) as u8).collect();
        (w, h, px)
    }

    #[test]
    fn a_geotiff_round_trips_with_its_georeference() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("o.tif");
        let (w, h, px) = image();
        let t = GeoTransform::north_up(412_345.5, 3_278_901.25, 0.0025);
        write_geotiff(&p, w, h, &px, &t, Some(32617)).unwrap();
        let o = read_geotiff(&p, None).unwrap();
        assert_eq!((o.width, o.height), (w, h));
        assert_eq!(o.pixels, px);
        assert_eq!(o.transform, t);
        assert_eq!(o.epsg, Some(32617));
        // The local frame: no EPSG code.
        write_geotiff(&p, w, h, &px, &t, None).unwrap();
        assert_eq!(read_geotiff(&p, None).unwrap().epsg, None);
    }

    #[test]
    fn a_bigtiff_with_a_model_transformation_reads_too() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("big.tif");
        let (w, h, px) = image();
        {
            let f = std::fs::File::create(&p).unwrap();
            let mut enc = TiffEncoder::new_big(f).unwrap();
            let mut img = enc
                .new_image::<colortype::RGB8>(w as u32, h as u32)
                .unwrap();
            let m = [
                0.004, 0.0, 0.0, 10.0, 0.0, -0.004, 0.0, 20.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0,
                1.0,
            ];
            img.encoder()
                .write_tag(Tag::ModelTransformationTag, &m[..])
                .unwrap();
            img.write_data(&px).unwrap();
        }
        let o = read_geotiff(&p, None).unwrap();
        assert_eq!(o.pixels, px);
        assert_eq!(o.transform, GeoTransform::north_up(10.0, 20.0, 0.004));
    }

    #[test]
    fn a_tiff_without_georeference_needs_a_world_file_or_a_fallback() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("plain.tif");
        let (w, h, px) = image();
        {
            let f = std::fs::File::create(&p).unwrap();
            let mut enc = TiffEncoder::new(f).unwrap();
            enc.write_image::<colortype::RGB8>(w as u32, h as u32, &px)
                .unwrap();
        }
        let e = read_geotiff(&p, None).unwrap_err();
        assert!(matches!(e, OrthoIoError::NoGeoreference { .. }), "{e}");
        assert!(e.to_string().contains("--gsd and --origin"), "{e}");
        let t = GeoTransform::north_up(1.0, 2.0, 0.004);
        assert_eq!(read_geotiff(&p, Some(t)).unwrap().transform, t);
        // A world file beside it: the centre of the top-left pixel.
        std::fs::write(
            p.with_extension("tfw"),
            "0.004\n0\n0\n-0.004\n1.002\n1.998\n",
        )
        .unwrap();
        let o = read_geotiff(&p, None).unwrap();
        assert!((o.transform.x0 - 1.0).abs() < 1e-12 && (o.transform.y0 - 2.0).abs() < 1e-12);
        std::fs::write(p.with_extension("tfw"), "0.004\n0.1\n0\n-0.004\n1\n2\n").unwrap();
        assert!(
            read_geotiff(&p, None)
                .unwrap_err()
                .to_string()
                .contains("rotated")
        );
    }

    #[test]
    fn grey_sixteen_bit_truncated_and_foreign_files_are_typed_errors() {
        let dir = tempfile::tempdir().unwrap();
        let grey = dir.path().join("grey.tif");
        {
            let f = std::fs::File::create(&grey).unwrap();
            let mut enc = TiffEncoder::new(f).unwrap();
            enc.write_image::<colortype::Gray8>(4, 4, &[0u8; 16])
                .unwrap();
        }
        let e = read_geotiff(&grey, None).unwrap_err();
        assert!(e.to_string().contains("single-band"), "{e}");
        let rgb16 = dir.path().join("rgb16.tif");
        {
            let f = std::fs::File::create(&rgb16).unwrap();
            let mut enc = TiffEncoder::new(f).unwrap();
            enc.write_image::<colortype::RGB16>(4, 4, &[0u16; 48])
                .unwrap();
        }
        let e = read_geotiff(&rgb16, None).unwrap_err();
        assert!(e.to_string().contains("16-bit"), "{e}");
        let (w, h, px) = image();
        let good = dir.path().join("good.tif");
        write_geotiff(
            &good,
            w,
            h,
            &px,
            &GeoTransform::north_up(0.0, 1.0, 0.01),
            None,
        )
        .unwrap();
        let bytes = std::fs::read(&good).unwrap();
        let cut = dir.path().join("cut.tif");
        std::fs::write(&cut, &bytes[..bytes.len() / 3]).unwrap();
        let e = read_geotiff(&cut, None).unwrap_err();
        assert!(e.to_string().contains("cut.tif"), "{e}");
        let foreign = dir.path().join("x.tif");
        std::fs::write(&foreign, b"hello, not a tiff").unwrap();
        assert!(matches!(
            read_geotiff(&foreign, None).unwrap_err(),
            OrthoIoError::Tiff { .. }
        ));
        assert!(matches!(
            read_geotiff(&dir.path().join("missing.tif"), None).unwrap_err(),
            OrthoIoError::Io { .. }
        ));
    }

    /// A tiled, uncompressed, little-endian RGB(A) GeoTIFF written by hand (the `tiff` crate
    /// writes strips only): an independent writer for the tiled reading path.
    fn write_tiled(
        path: &Path,
        w: usize,
        h: usize,
        px: &[u8],
        tile: (usize, usize),
        channels: usize,
        t: &GeoTransform,
    ) {
        let (tw, th) = tile;
        let (across, down) = (w.div_ceil(tw), h.div_ceil(th));
        let mut data = Vec::new();
        let mut offsets = Vec::new();
        for ty in 0..down {
            for tx in 0..across {
                offsets.push(data.len());
                for y in 0..th {
                    for x in 0..tw {
                        let (gx, gy) = (tx * tw + x, ty * th + y);
                        // Padding beyond the image: a colour the reader must not show.
                        let rgb = if gx < w && gy < h {
                            let i = 3 * (gy * w + gx);
                            [px[i], px[i + 1], px[i + 2]]
                        } else {
                            [255, 0, 255]
                        };
                        data.extend_from_slice(&rgb);
                        if channels == 4 {
                            data.push(200);
                        }
                    }
                }
            }
        }
        let tile_bytes = tw * th * channels;
        // Layout: header (8), pixel data, then the IFD and its out-of-line values.
        let mut out = vec![b'I', b'I', 42, 0, 0, 0, 0, 0];
        let base = out.len();
        out.extend_from_slice(&data);
        let mut extra: Vec<u8> = Vec::new();
        let ifd_at = out.len();
        let n_entries = 14usize;
        let extra_at = ifd_at + 2 + 12 * n_entries + 4;
        let mut entries: Vec<(u16, u16, u32, Vec<u8>)> = Vec::new();
        let short = |v: &[u16]| v.iter().flat_map(|x| x.to_le_bytes()).collect::<Vec<u8>>();
        let long = |v: &[u32]| v.iter().flat_map(|x| x.to_le_bytes()).collect::<Vec<u8>>();
        let double = |v: &[f64]| v.iter().flat_map(|x| x.to_le_bytes()).collect::<Vec<u8>>();
        let bits = vec![8u16; channels];
        entries.push((256, 4, 1, long(&[w as u32])));
        entries.push((257, 4, 1, long(&[h as u32])));
        entries.push((258, 3, channels as u32, short(&bits)));
        entries.push((259, 3, 1, short(&[1])));
        entries.push((262, 3, 1, short(&[2])));
        entries.push((277, 3, 1, short(&[channels as u16])));
        entries.push((284, 3, 1, short(&[1])));
        entries.push((322, 4, 1, long(&[tw as u32])));
        entries.push((323, 4, 1, long(&[th as u32])));
        let offs: Vec<u32> = offsets.iter().map(|o| (base + o) as u32).collect();
        entries.push((324, 4, offs.len() as u32, long(&offs)));
        entries.push((
            325,
            4,
            offs.len() as u32,
            long(&vec![tile_bytes as u32; offs.len()]),
        ));
        entries.push((338, 3, 1, short(&[if channels == 4 { 2 } else { 0 }])));
        entries.push((33550, 12, 3, double(&[t.dx, -t.dy, 0.0])));
        entries.push((33922, 12, 6, double(&[0.0, 0.0, 0.0, t.x0, t.y0, 0.0])));
        if channels == 3 {
            // No ExtraSamples for RGB: replace it by a harmless duplicate-free tag (Software).
            entries.retain(|e| e.0 != 338);
            entries.push((305, 2, 4, b"aps\0".to_vec()));
        }
        entries.sort_by_key(|e| e.0);
        assert_eq!(entries.len(), n_entries);
        out.extend_from_slice(&(n_entries as u16).to_le_bytes());
        for (tag, ty, count, bytes) in &entries {
            out.extend_from_slice(&tag.to_le_bytes());
            out.extend_from_slice(&ty.to_le_bytes());
            out.extend_from_slice(&count.to_le_bytes());
            if bytes.len() <= 4 {
                let mut b = bytes.clone();
                b.resize(4, 0);
                out.extend_from_slice(&b);
            } else {
                let at = extra_at + extra.len();
                out.extend_from_slice(&(at as u32).to_le_bytes());
                extra.extend_from_slice(bytes);
                if extra.len() % 2 == 1 {
                    extra.push(0);
                }
            }
        }
        out.extend_from_slice(&0u32.to_le_bytes());
        out.extend_from_slice(&extra);
        out[4..8].copy_from_slice(&(ifd_at as u32).to_le_bytes());
        std::fs::write(path, out).unwrap();
    }

    #[test]
    fn a_tiled_geotiff_reads_band_by_band_as_a_whole_image() {
        let dir = tempfile::tempdir().unwrap();
        let (w, h) = (101, 67);
        let px: Vec<u8> = (0..w * h * 3).map(|i| (i * 13 % 253) as u8).collect();
        let t = GeoTransform::north_up(5.0, 7.0, 0.003);
        for (channels, tile) in [(3, (16, 16)), (4, (32, 16)), (3, (128, 128))] {
            let p = dir.path().join(format!("tiled-{channels}-{}.tif", tile.0));
            write_tiled(&p, w, h, &px, tile, channels, &t);
            let o = read_geotiff(&p, None).unwrap();
            assert_eq!((o.width, o.height), (w, h));
            assert!(o.pixels == px, "{channels} channels, tiles {tile:?}");
            assert_eq!(o.transform, t);
            // Bands of odd heights, crossing tile rows anywhere.
            let mut r = OrthoReader::open(&p, None).unwrap();
            let mut band = Vec::new();
            for (y0, rows) in [(0, 1), (5, 13), (15, 2), (31, 36), (66, 1), (10, 0)] {
                r.read_rows(y0, rows, &mut band).unwrap();
                assert!(
                    band[..] == px[y0 * w * 3..(y0 + rows) * w * 3],
                    "rows {y0}+{rows}"
                );
            }
            let e = r.read_rows(60, 10, &mut band).unwrap_err();
            assert!(e.to_string().contains("60..70"), "{e}");
        }
    }

    #[test]
    fn a_striped_tiff_reads_band_by_band_decoding_only_its_strips() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("strips.tif");
        let (w, h, px) = image();
        {
            let f = std::fs::File::create(&p).unwrap();
            let mut enc = TiffEncoder::new(f).unwrap();
            let mut img = enc
                .new_image::<colortype::RGB8>(w as u32, h as u32)
                .unwrap();
            img.rows_per_strip(4).unwrap();
            img.encoder()
                .write_tag(Tag::ModelPixelScaleTag, &[0.01, 0.01, 0.0][..])
                .unwrap();
            img.encoder()
                .write_tag(Tag::ModelTiepointTag, &[0.0, 0.0, 0.0, 1.0, 2.0, 0.0][..])
                .unwrap();
            img.write_data(&px).unwrap();
        }
        let mut r = OrthoReader::open(&p, None).unwrap();
        assert!(
            matches!(
                r.source,
                Source::Tiff {
                    chunks: Chunks::Strips { rows: 4 },
                    ..
                }
            ),
            "{r:?}"
        );
        let mut band = Vec::new();
        for (y0, rows) in [(0, 23), (3, 2), (4, 4), (22, 1), (7, 9)] {
            r.read_rows(y0, rows, &mut band).unwrap();
            assert!(
                band[..] == px[y0 * w * 3..(y0 + rows) * w * 3],
                "rows {y0}+{rows}"
            );
        }
    }
}
