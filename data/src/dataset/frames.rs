//! An episode's pictures in a dataset (`aurl collect --frames N`): N frames from the cell's
//! third-person camera, equally spaced through the clip, one PNG each beside the episode's WAV
//! (`episodes/000123.frame-0.png` ...), for the paper's video baseline and for a reader to
//! look at. PNG rather than the WebP of videos: lossless, so that features computed from a
//! dataset's frames are those of the rendered pixels, and read by every image library. Each
//! row lists its frames with their checksums, as it does its WAV.

use super::{Layout, invalid, limits, sha256_hex};
use serde::{Deserialize, Serialize};

/// The most frames a dataset stores per episode (each adds a line to the row, which is
/// bounded; the paper takes five).
pub const MAX_FRAMES_PER_EPISODE: usize = 64;

/// What `dataset.json` says of the frames: `count` per episode, RGB at `width` x `height`,
/// equally spaced through the clip ([`aurl_gym::FrameRequest::spaced`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct FrameSpec {
    pub count: usize,
    pub width: u32,
    pub height: u32,
}

impl FrameSpec {
    /// Refuses no frames, more than [`MAX_FRAMES_PER_EPISODE`], and sides beyond what a
    /// backend films ([`aurl_gym::frames::MAX_SIDE`]).
    pub fn check(&self) -> Result<(), String> {
        limits::within("frames.count", self.count, 1, MAX_FRAMES_PER_EPISODE)?;
        for (side, v) in [("frames.width", self.width), ("frames.height", self.height)] {
            limits::within(side, v as usize, 1, aurl_gym::frames::MAX_SIDE as usize)?;
        }
        Ok(())
    }

    /// The frames each episode is filmed with, through a clip of `clip_seconds`.
    pub fn request(&self, clip_seconds: f64) -> Result<aurl_gym::FrameRequest, String> {
        aurl_gym::FrameRequest::spaced(self.width, self.height, self.count, clip_seconds)
            .map_err(|e| e.to_string())
    }

    /// The size of one RGB frame, bytes.
    fn rgb_bytes(&self) -> usize {
        self.width as usize * self.height as usize * 3
    }
}

/// One stored frame of a row: its file (relative to the dataset directory) and SHA-256.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct FrameFile {
    pub file: String,
    pub sha256: String,
}

impl Layout {
    /// Frame `k` of an episode, relative to the dataset directory.
    pub fn frame_name(episode: usize, k: usize) -> String {
        format!("episodes/{episode:06}.frame-{k}.png")
    }

    pub fn frame(&self, episode: usize, k: usize) -> std::path::PathBuf {
        self.root.join(Self::frame_name(episode, k))
    }
}

/// `rgb` (rows from the top) as an 8-bit RGB PNG.
pub fn encode_png(width: u32, height: u32, rgb: &[u8]) -> Result<Vec<u8>, String> {
    let mut bytes = Vec::new();
    let mut encoder = png::Encoder::new(&mut bytes, width, height);
    encoder.set_color(png::ColorType::Rgb);
    encoder.set_depth(png::BitDepth::Eight);
    let mut writer = encoder.write_header().map_err(|e| e.to_string())?;
    writer.write_image_data(rgb).map_err(|e| e.to_string())?;
    writer.finish().map_err(|e| e.to_string())?;
    Ok(bytes)
}

/// A PNG's pixels as 8-bit RGB, if it is `spec`'s size and colour type; else what it is.
/// The header is read before any pixel, so a file claiming a vast image is refused unread.
pub fn decode_png(bytes: &[u8], spec: &FrameSpec) -> Result<Vec<u8>, String> {
    let decoder = png::Decoder::new(std::io::Cursor::new(bytes));
    let mut reader = decoder.read_info().map_err(|e| format!("not a PNG: {e}"))?;
    let info = reader.info();
    if (info.width, info.height) != (spec.width, spec.height)
        || info.color_type != png::ColorType::Rgb
        || info.bit_depth != png::BitDepth::Eight
    {
        return Err(format!(
            "{}x{} {:?} {:?}-bit; the dataset's frames are {}x{} 8-bit RGB",
            info.width, info.height, info.color_type, info.bit_depth as u8, spec.width, spec.height
        ));
    }
    let mut rgb = vec![0; spec.rgb_bytes()];
    reader
        .next_frame(&mut rgb)
        .map_err(|e| format!("not a whole PNG: {e}"))?;
    Ok(rgb)
}

/// Encodes and writes an episode's `frames` (each atomically) and returns the row's list of
/// them. Refuses frames that are not `spec`'s count and size, naming what they are.
pub fn write_frames(
    layout: &Layout,
    episode: usize,
    spec: &FrameSpec,
    frames: &aurl_gym::Frames,
    durability: super::Durability,
) -> Result<Vec<FrameFile>, super::DatasetError> {
    let first = layout.frame(episode, 0);
    if frames.rgb.len() != spec.count || (frames.width, frames.height) != (spec.width, spec.height)
    {
        return Err(invalid(
            &first,
            format!(
                "the backend filmed {} frames of {}x{}; the dataset stores {} of {}x{}",
                frames.rgb.len(),
                frames.width,
                frames.height,
                spec.count,
                spec.width,
                spec.height
            ),
        ));
    }
    let mut files = Vec::with_capacity(spec.count);
    for (k, rgb) in frames.rgb.iter().enumerate() {
        let path = layout.frame(episode, k);
        let bytes = encode_png(spec.width, spec.height, rgb).map_err(|e| invalid(&path, e))?;
        super::durable::write_durably(&path, &bytes, durability)?;
        files.push(FrameFile {
            file: Layout::frame_name(episode, k),
            sha256: sha256_hex(&bytes),
        });
    }
    Ok(files)
}

/// The bytes of frame `k` of a row, if its file is there with the row's checksum; else what is
/// wrong (without the path). Frames are small (a 640x480 PNG is under a megabyte) but a file
/// grown by accident is refused by its size before it is read.
pub(crate) fn read_frame(
    layout: &Layout,
    record: &super::Record,
    k: usize,
) -> Result<Vec<u8>, String> {
    let listed = &record.frames[k];
    let path = layout.frame(record.episode, k);
    let size = match std::fs::metadata(&path) {
        Ok(m) => m.len(),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Err("missing".into()),
        Err(e) => return Err(e.to_string()),
    };
    // An RGB PNG is never much larger than its raw pixels.
    let bound = 2 * (aurl_gym::frames::MAX_SIDE as u64).pow(2) * 3;
    if size > bound {
        return Err(format!("{size} bytes, more than any frame can need"));
    }
    let bytes = std::fs::read(&path).map_err(|e| e.to_string())?;
    let sum = sha256_hex(&bytes);
    if sum != listed.sha256 {
        return Err(format!(
            "checksum {sum} differs from its row's {}",
            listed.sha256
        ));
    }
    Ok(bytes)
}

/// Whether a row's frames are all there with their checksums, as many as `spec` says; the
/// first problem, with the file, if not.
pub(crate) fn check_frames_present(
    layout: &Layout,
    spec: Option<&FrameSpec>,
    record: &super::Record,
) -> Result<(), String> {
    let count = spec.map_or(0, |s| s.count);
    if record.frames.len() != count {
        return Err(format!(
            "{}: {} frames listed; the dataset stores {count} an episode",
            layout.record(record.episode).display(),
            record.frames.len()
        ));
    }
    for k in 0..count {
        read_frame(layout, record, k)
            .map_err(|why| format!("{}: {why}", layout.frame(record.episode, k).display()))?;
    }
    Ok(())
}

/// Episode `episode`'s frames read back as RGB, in order, each checked against its row.
pub fn read_frames(
    layout: &Layout,
    spec: &FrameSpec,
    record: &super::Record,
) -> Result<Vec<Vec<u8>>, super::DatasetError> {
    if record.frames.len() != spec.count {
        return Err(invalid(
            &layout.record(record.episode),
            format!(
                "{} frames listed; the dataset stores {} an episode",
                record.frames.len(),
                spec.count
            ),
        ));
    }
    (0..spec.count)
        .map(|k| {
            let path = layout.frame(record.episode, k);
            read_frame(layout, record, k)
                .and_then(|bytes| decode_png(&bytes, spec))
                .map_err(|why| invalid(&path, why))
        })
        .collect()
}

/// Whether `name` (a file in `episodes/`) is frame `k < count` of `episode`.
pub(crate) fn is_frame_of(name: &str, episode: usize, count: usize) -> bool {
    (0..count).any(|k| Layout::frame_name(episode, k) == format!("episodes/{name}"))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn spec() -> FrameSpec {
        FrameSpec {
            count: 2,
            width: 3,
            height: 2,
        }
    }

    #[test]
    fn a_png_round_trips_its_pixels() {
        let rgb: Vec<u8> = (0..18).map(|v| v * 13).collect();
        let png = encode_png(3, 2, &rgb).unwrap();
        assert_eq!(&png[1..4], b"PNG");
        assert_eq!(decode_png(&png, &spec()).unwrap(), rgb);
    }

    #[test]
    fn a_png_of_another_size_or_kind_is_refused_by_what_it_is() {
        let png = encode_png(2, 3, &[0; 18]).unwrap();
        let e = decode_png(&png, &spec()).unwrap_err();
        assert!(e.contains("2x3") && e.contains("3x2"), "{e}");
        let e = decode_png(b"GIF89a....", &spec()).unwrap_err();
        assert!(e.starts_with("not a PNG"), "{e}");
        let mut cut = encode_png(3, 2, &[7; 18]).unwrap();
        cut.truncate(cut.len() - 20);
        assert!(decode_png(&cut, &spec()).is_err());
    }

    #[test]
    fn specs_are_bounded_by_field() {
        assert!(spec().check().is_ok());
        for (bad, field) in [
            (FrameSpec { count: 0, ..spec() }, "frames.count"),
            (
                FrameSpec {
                    count: 65,
                    ..spec()
                },
                "frames.count",
            ),
            (FrameSpec { width: 0, ..spec() }, "frames.width"),
            (
                FrameSpec {
                    height: 5000,
                    ..spec()
                },
                "frames.height",
            ),
        ] {
            let e = bad.check().unwrap_err();
            assert!(e.contains(field), "{e}");
        }
    }

    #[test]
    fn frame_names_are_the_episodes_own() {
        assert_eq!(Layout::frame_name(12, 4), "episodes/000012.frame-4.png");
        assert!(is_frame_of("000012.frame-4.png", 12, 5));
        assert!(!is_frame_of("000012.frame-5.png", 12, 5));
        assert!(!is_frame_of("000013.frame-0.png", 12, 5));
        assert!(!is_frame_of("000012.frame-04.png", 12, 5));
    }
}
