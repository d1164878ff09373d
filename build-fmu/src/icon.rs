//! `model.png`: a 64 x 64 icon per FMU (FMI 2.0 §2.3), drawn here and written as a PNG with
//! stored (uncompressed) deflate blocks, so no image crate is needed: a rounded square in the
//! FMU's colour with a two-link arm (plant), a fuzzy membership triangle (DAFC), a PI step
//! (MFPIC) or the cubic reference curve (trajectory), in white.

const SIZE: usize = 64;

fn colour(model_identifier: &str) -> [u8; 3] {
    match model_identifier {
        "Trajectory" => [106, 61, 154],
        "Dafc" => [51, 160, 44],
        "Mfpic" => [255, 127, 0],
        _ => [31, 120, 180], // the plant, whatever its robot's name
    }
}

/// Distance from p to the segment a-b.
fn distance(p: (f64, f64), a: (f64, f64), b: (f64, f64)) -> f64 {
    let (dx, dy) = (b.0 - a.0, b.1 - a.1);
    let t = (((p.0 - a.0) * dx + (p.1 - a.1) * dy) / (dx * dx + dy * dy)).clamp(0.0, 1.0);
    ((p.0 - a.0 - t * dx).powi(2) + (p.1 - a.1 - t * dy).powi(2)).sqrt()
}

/// The white strokes of the icon, as a polyline in pixel coordinates (y down).
fn strokes(model_identifier: &str) -> Vec<(f64, f64)> {
    match model_identifier {
        "Trajectory" => (0..=20)
            .map(|k| {
                let s = k as f64 / 20.0;
                (
                    12.0 + 40.0 * s,
                    50.0 - 36.0 * (3.0 * s * s - 2.0 * s * s * s),
                )
            })
            .collect(),
        "Dafc" => vec![
            (10.0, 50.0),
            (22.0, 50.0),
            (32.0, 16.0),
            (42.0, 50.0),
            (54.0, 50.0),
        ],
        "Mfpic" => vec![(10.0, 50.0), (22.0, 50.0), (22.0, 26.0), (54.0, 14.0)],
        _ => vec![(14.0, 52.0), (30.0, 30.0), (52.0, 22.0)],
    }
}

fn pixels(model_identifier: &str) -> Vec<[u8; 4]> {
    let [r, g, b] = colour(model_identifier);
    let line = strokes(model_identifier);
    let mut out = vec![[0, 0, 0, 0]; SIZE * SIZE];
    for y in 0..SIZE {
        for x in 0..SIZE {
            let p = (x as f64 + 0.5, y as f64 + 0.5);
            // rounded square, corner radius 10
            let cx = p.0.clamp(12.0, 52.0);
            let cy = p.1.clamp(12.0, 52.0);
            let inside = ((p.0 - cx).powi(2) + (p.1 - cy).powi(2)).sqrt() <= 10.0;
            if !inside {
                continue;
            }
            let d = line
                .windows(2)
                .map(|w| distance(p, w[0], w[1]))
                .fold(f64::INFINITY, f64::min);
            let joint = line
                .iter()
                .map(|&q| ((p.0 - q.0).powi(2) + (p.1 - q.1).powi(2)).sqrt())
                .fold(f64::INFINITY, f64::min);
            let white = d <= 2.5 || (model_identifier != "Trajectory" && joint <= 4.0);
            out[y * SIZE + x] = if white {
                [255, 255, 255, 255]
            } else {
                [r, g, b, 255]
            };
        }
    }
    out
}

fn crc32(bytes: &[u8]) -> u32 {
    let mut crc = 0xffff_ffffu32;
    for &b in bytes {
        crc ^= u32::from(b);
        for _ in 0..8 {
            crc = if crc & 1 != 0 {
                (crc >> 1) ^ 0xedb8_8320
            } else {
                crc >> 1
            };
        }
    }
    !crc
}

fn adler32(bytes: &[u8]) -> u32 {
    let (mut a, mut b) = (1u32, 0u32);
    for &x in bytes {
        a = (a + u32::from(x)) % 65_521;
        b = (b + a) % 65_521;
    }
    (b << 16) | a
}

fn chunk(out: &mut Vec<u8>, kind: &[u8; 4], data: &[u8]) {
    out.extend_from_slice(&(data.len() as u32).to_be_bytes());
    let start = out.len();
    out.extend_from_slice(kind);
    out.extend_from_slice(data);
    let crc = crc32(&out[start..]);
    out.extend_from_slice(&crc.to_be_bytes());
}

/// The PNG bytes of the icon of `model_identifier` (RGBA, 8 bit).
pub fn model_png(model_identifier: &str) -> Vec<u8> {
    let mut raw = Vec::with_capacity(SIZE * (SIZE * 4 + 1));
    for row in pixels(model_identifier).chunks(SIZE) {
        raw.push(0); // filter: none
        for p in row {
            raw.extend_from_slice(p);
        }
    }
    // zlib stream of stored deflate blocks (at most 65535 bytes each)
    let mut zlib = vec![0x78, 0x01];
    let blocks: Vec<&[u8]> = raw.chunks(65_535).collect();
    for (k, block) in blocks.iter().enumerate() {
        zlib.push(u8::from(k + 1 == blocks.len()));
        let len = block.len() as u16;
        zlib.extend_from_slice(&len.to_le_bytes());
        zlib.extend_from_slice(&(!len).to_le_bytes());
        zlib.extend_from_slice(block);
    }
    zlib.extend_from_slice(&adler32(&raw).to_be_bytes());
    let mut png = b"\x89PNG\r\n\x1a\n".to_vec();
    let mut header = Vec::new();
    header.extend_from_slice(&(SIZE as u32).to_be_bytes());
    header.extend_from_slice(&(SIZE as u32).to_be_bytes());
    header.extend_from_slice(&[8, 6, 0, 0, 0]); // 8 bit, RGBA, deflate, adaptive filter, no interlace
    chunk(&mut png, b"IHDR", &header);
    chunk(&mut png, b"IDAT", &zlib);
    chunk(&mut png, b"IEND", &[]);
    png
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn checksums_match_their_reference_values() {
        // the standard check values of CRC-32 and Adler-32 for "123456789"
        assert_eq!(crc32(b"123456789"), 0xcbf4_3926);
        assert_eq!(adler32(b"123456789"), 0x091e_01de);
    }

    #[test]
    fn each_fmu_gets_a_distinct_png() {
        let pngs: Vec<Vec<u8>> = ["Trajectory", "Plant", "Dafc", "Mfpic"]
            .iter()
            .map(|m| model_png(m))
            .collect();
        for png in &pngs {
            assert_eq!(&png[..8], b"\x89PNG\r\n\x1a\n");
            assert_eq!(&png[12..16], b"IHDR");
            assert!(png.ends_with(&[0xae, 0x42, 0x60, 0x82]), "IEND's CRC");
        }
        for i in 0..pngs.len() {
            for j in i + 1..pngs.len() {
                assert_ne!(pngs[i], pngs[j]);
            }
        }
        assert_eq!(
            model_png("UR5"),
            model_png("Plant"),
            "any plant gets the plant's icon"
        );
    }
}
