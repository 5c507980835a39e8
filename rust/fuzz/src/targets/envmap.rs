//! The environment-image target (median cut into lights).

use super::*;

// ---------------------------------------------------------------- environment images

/// An input: `w: u64`, `h: u64`, `channels: u8`, `k: u16` (little-endian), then f32 pixels.
pub fn envmap_input(w: u64, h: u64, channels: u8, k: u16, px: &[f32]) -> Vec<u8> {
    let mut b = Vec::new();
    b.extend_from_slice(&w.to_le_bytes());
    b.extend_from_slice(&h.to_le_bytes());
    b.push(channels);
    b.extend_from_slice(&k.to_le_bytes());
    px.iter().for_each(|v| b.extend_from_slice(&v.to_le_bytes()));
    b
}

pub(super) fn run_envmap(input: &[u8]) -> Outcome {
    let mut out = Outcome::default();
    if input.len() < 19 {
        return out;
    }
    let u64_at = |o: usize| u64::from_le_bytes(input[o..o + 8].try_into().unwrap_or([0; 8]));
    let (w, h, channels, k) =
        (u64_at(0) as usize, u64_at(8) as usize, input[16] as usize, u16::from_le_bytes([input[17], input[18]]) as usize);
    let px: Vec<f32> = input[19..].chunks_exact(4).map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]])).collect();
    if let Some(lights) = out.add(flakelab_core::preview::envmap::median_cut(&px, w, h, channels, k)) {
        assert!(!lights.is_empty() && lights.len() <= k, "{} lights for k = {k}", lights.len());
        for l in &lights {
            let n = l.direction.iter().map(|v| v * v).sum::<f64>().sqrt();
            assert!((n - 1.0).abs() < 1e-9, "a light direction of length {n}");
            assert!(l.irradiance.iter().all(|v| v.is_finite() && *v >= 0.0), "irradiance {:?}", l.irradiance);
        }
    }
    out
}

pub(super) fn envmap_seeds() -> Vec<Vec<u8>> {
    let sky: Vec<f32> = (0..8 * 4 * 3).map(|i| (i % 7) as f32 * 0.5).collect();
    let rgba: Vec<f32> = (0..4 * 2 * 4).map(|i| if i % 4 == 3 { 1.0 } else { 2.0 }).collect();
    vec![
        envmap_input(8, 4, 3, 6, &sky),
        envmap_input(4, 2, 4, 1, &rgba),
        envmap_input(4, 2, 4, 1024, &rgba),
        envmap_input(1, 1, 3, 2, &[1.0, f32::NAN, 0.0]),
        envmap_input(3, 1, 3, 2, &[1.0, 2.0, 3.0, -1.0, 0.0, 0.0, 1.0, 1.0, 1.0]),
    ]
}
