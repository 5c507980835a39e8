//! The per-view G-buffer of the exact preview ([Ershov2004] Sect. 8: "for every view and every
//! pixel, all data required by the local illumination model is precomputed and stored to a disc"):
//! what a Cycles pass writes (position, shading normal, the paint mask, and per light the
//! irradiance it delivers with visibility), converted once into Flakelab's own EXR
//! (`flakelab.gbuffer/1`) with the view's camera and light rig in its header.
//!
//! Blender's multilayer EXR is read in both layouts (BLENDER_NOTES.md): 4.5 writes one part with
//! short pass names (`ViewLayer.IndexOB.X`), 5.0 one part per pass with long names
//! (`ViewLayer.Object Index.X`). Light groups are `ViewLayer.Combined_<group>.{R,G,B}` in both.
//! The pass renders every object with a white Lambertian override and direct light only, so a
//! light group's value is E·cos·V/π: π times it is the irradiance the preview multiplies the BRDF
//! by (Cycles integrates area lights, spot cones, falloff and shadows into it).

use crate::error::{excerpt, shorten, Error, Location, Result};
use serde::{Deserialize, Serialize};
use std::collections::HashMap;
use std::f32::consts::PI;

pub const FORMAT: &str = "flakelab.gbuffer/2";
/// The format before the coverage channel; read, with full coverage at every paint pixel.
pub const FORMAT_1: &str = "flakelab.gbuffer/1";

/// The mask's value at a paint pixel on a silhouette (1 inside the paint, 0 outside).
pub const EDGE: f32 = 0.5;

/// The view's camera, in world space (metres).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Camera {
    pub position: [f64; 3],
    /// Unit vector along the view axis (Blender's camera −Z).
    pub forward: [f64; 3],
    /// Orthographic: every pixel sees along `forward`.
    pub ortho: bool,
    /// Perspective: the angle one pixel subtends at the image centre (radians); orthographic: the
    /// width of one pixel (metres). Sets the pixel's footprint on the paint for the sparkle.
    pub pixel_scale: f64,
}

/// A light of the rig as the preview needs it: where the light is (for the direction from each
/// pixel) and how large it looks (for the widening of the lobes). Its strength, colour, shape,
/// falloff and shadowing are all in the irradiance pass.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "lowercase")]
pub enum Light {
    /// A point or spot light at `position` with `radius` (m).
    Point { name: String, position: [f64; 3], radius: f64 },
    /// An area light: centre, the unit direction it emits into, and its area (m²).
    Area { name: String, position: [f64; 3], normal: [f64; 3], area: f64 },
    /// A distant light (sun, or one direction of the environment): unit vector towards it, and its
    /// angular diameter (radians).
    Sun { name: String, direction: [f64; 3], angle: f64 },
}

impl Light {
    pub fn name(&self) -> &str {
        match self {
            Light::Point { name, .. } | Light::Area { name, .. } | Light::Sun { name, .. } => name,
        }
    }
}

/// The header of a G-buffer: what it was made from and for.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Meta {
    pub format: String,
    /// The predefined view (camera) it belongs to.
    pub view: String,
    /// A digest of everything the pass depends on (geometry, cameras, lights, world, resolution),
    /// computed by the caller; a cache whose key differs from the scene's is stale.
    pub scene_key: String,
    pub width: usize,
    pub height: usize,
    pub camera: Camera,
    /// The light groups' order is this list's order: light k is `Combined_<group_prefix>k`.
    pub lights: Vec<Light>,
    /// Object index (pass_index) that marks the painted objects in the pass.
    #[serde(default = "one")]
    pub paint_index: u32,
    #[serde(default)]
    pub group_prefix: String,
    #[serde(default)]
    pub made_by: String,
}

fn one() -> u32 {
    1
}

/// A view's G-buffer in memory: images `width × height`, top row first (as EXR stores them).
#[derive(Debug, Clone, PartialEq)]
pub struct GBuffer {
    pub meta: Meta,
    /// 1 where the pixel shows the paint, [`EDGE`] on its silhouette, 0 elsewhere.
    pub mask: Vec<f32>,
    pub position: Vec<[f32; 3]>,
    pub normal: Vec<[f32; 3]>,
    /// The share of the pixel the paint covers (0–1): the preview shows
    /// `backdrop + coverage · paint`.
    pub coverage: Vec<f32>,
    /// What the pixel shows where it is not paint (the floor, the sky), linear RGB, already
    /// weighted by the share not covered by paint.
    pub backdrop: Vec<[f32; 3]>,
    /// Per light, per pixel: irradiance E·cos·V (linear RGB, W/m² in Blender's units).
    pub irradiance: Vec<Vec<[f32; 3]>>,
    /// The environment's reflection for the gloss, where the pass traced it (the core's pass
    /// under an environment); a Cycles pass has none, and the preview then widens the regions'
    /// gloss as it does for every light.
    pub env: Option<EnvGloss>,
}

/// Per paint pixel, the world's radiance along the mirror direction prefiltered at the gloss
/// widths `widths`, times that direction's visibility (`envgloss.rs`); `lights` are the rig's
/// lights that are the environment's regions, whose gloss this replaces.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EnvGloss {
    pub lights: Vec<usize>,
    pub widths: Vec<f64>,
    #[serde(skip)]
    pub radiance: Vec<Vec<[f32; 3]>>,
}

fn parse_err(path: &str, reason: impl Into<String>) -> Error {
    Error::parse(path, Location::File, reason)
}

/// The most pixels a G-buffer has (and each part of an EXR read as one).
pub const MAX_PIXELS: usize = 64 << 20;

/// How many bytes of pixels one byte of an EXR can hold at most: deflate (ZIP) packs at most
/// 1032:1, RLE 64:1, PIZ, PXR24 and B44 less; more is a header that claims what the file lacks.
const MAX_PACKING: u64 = 1100;

/// Refuses an EXR whose headers claim more pixels than a G-buffer has, or more than its length
/// can hold, before any pixel buffer is allocated (the exr crate allocates every channel at the
/// size the header claims, up to 2³⁰ × 2³⁰, before it reads a block).
fn check_claims(path: &str) -> Result<()> {
    let refuse = |why: String| Err(parse_err(path, format!("not a readable EXR (truncated or damaged?): {why}")));
    let len = std::fs::metadata(path).map_err(|e| crate::error::Error::io(path, &e))?.len();
    let meta = match exr::meta::MetaData::read_from_file(path, false) {
        Ok(m) => m,
        Err(e) => return refuse(shorten(&e.to_string())),
    };
    let mut claimed: u64 = 0;
    for h in meta.headers.iter() {
        let (w, ht) = (h.layer_size.width() as u64, h.layer_size.height() as u64);
        if w.saturating_mul(ht) > MAX_PIXELS as u64 {
            return refuse(format!("its header claims {w}×{ht} pixels; a G-buffer has at most {MAX_PIXELS}"));
        }
        let per_pixel: u64 = h.channels.list.iter().map(|c| c.sample_type.bytes_per_sample() as u64).sum();
        claimed = claimed.saturating_add(w * ht * per_pixel);
        // Every block has its 8-byte entry in the offset table.
        if (h.chunk_count as u64).saturating_mul(8) > len {
            return refuse(format!("its header claims {} blocks, more than its {len} bytes can index", h.chunk_count));
        }
    }
    if claimed > MAX_PACKING * len + (1 << 20) {
        return refuse(format!("its header claims {claimed} bytes of pixels, more than its {len} bytes can hold in any EXR compression"));
    }
    Ok(())
}

/// Every channel of every part, by its full name (`layer.channel` where the channel name does
/// not already carry the layer's), as f32.
fn read_channels(path: &str) -> Result<(usize, usize, HashMap<String, Vec<f32>>, Vec<(String, String)>)> {
    use exr::prelude::*;
    check_claims(path)?;
    let image = read_all_flat_layers_from_file(path).map_err(|e| match e {
        exr::error::Error::Io(io) if io.kind() == std::io::ErrorKind::NotFound => crate::error::Error::io(path, &io),
        e => parse_err(path, format!("not a readable EXR (truncated or damaged?): {}", shorten(&e.to_string()))),
    })?;
    let mut size = None;
    let mut channels = HashMap::new();
    let mut attrs = Vec::new();
    for layer in image.layer_data.iter() {
        let s = (layer.size.width(), layer.size.height());
        if *size.get_or_insert(s) != s {
            return Err(parse_err(path, format!("parts of different sizes ({}×{} and {}×{})", s.0, s.1, size.unwrap().0, size.unwrap().1)));
        }
        for (k, v) in layer.attributes.other.iter() {
            if let AttributeValue::Text(t) = v {
                attrs.push((k.to_string(), t.to_string()));
            }
        }
        let prefix = layer.attributes.layer_name.as_ref().map(|t| t.to_string());
        for ch in layer.channel_data.list.iter() {
            let name = ch.name.to_string();
            let full = match &prefix {
                Some(p) if !name.starts_with(&format!("{p}.")) => format!("{p}.{name}"),
                _ => name,
            };
            let data: Vec<f32> = match &ch.sample_data {
                FlatSamples::F16(v) => v.iter().map(|x| x.to_f32()).collect(),
                FlatSamples::F32(v) => v.clone(),
                FlatSamples::U32(v) => v.iter().map(|&x| x as f32).collect(),
            };
            channels.insert(full, data);
        }
    }
    let (w, h) = size.ok_or_else(|| parse_err(path, "an EXR without image parts"))?;
    Ok((w, h, channels, attrs))
}

/// Finds a pass's channels in a Blender EXR: `<any view layer>.<one of names>.<c>`.
fn find_pass<'a>(path: &str, ch: &'a HashMap<String, Vec<f32>>, names: &[&str], comps: &[&str]) -> Result<Vec<&'a Vec<f32>>> {
    let mut out = Vec::new();
    for c in comps {
        let hit = ch.iter().find(|(k, _)| names.iter().any(|n| k.ends_with(&format!(".{n}.{c}")) || *k == &format!("{n}.{c}")));
        match hit {
            Some((_, v)) => out.push(v),
            None => {
                return Err(parse_err(
                    path,
                    format!("no {} pass (channel {}.{c}) — was the pass enabled?", excerpt(names[0]), excerpt(&names.join("|"))),
                ));
            }
        }
    }
    Ok(out)
}

fn triples(v: &[&Vec<f32>], scale: f32) -> Vec<[f32; 3]> {
    (0..v[0].len()).map(|i| [v[0][i] * scale, v[1][i] * scale, v[2][i] * scale]).collect()
}

impl GBuffer {
    /// Converts Blender's pass (`passes`: Position, Normal, Object Index and one light group per
    /// light, rendered with the white override and direct light only) and, optionally, the
    /// view's ordinary render (`backdrop`, its Combined pass) into a G-buffer. `meta` is the
    /// JSON of [`Meta`].
    pub fn from_blender(passes: &str, backdrop: Option<&str>, meta: &str) -> Result<GBuffer> {
        let meta: Meta = serde_json::from_str(meta).map_err(|e| parse_err("<g-buffer meta>", shorten(&e.to_string())))?;
        meta.validate("<g-buffer meta>")?;
        let (w, h, ch, _) = read_channels(passes)?;
        if (w, h) != (meta.width, meta.height) {
            return Err(parse_err(passes, format!("{w}×{h} pixels, the view is {}×{}", meta.width, meta.height)));
        }
        let position = triples(&find_pass(passes, &ch, &["Position"], &["X", "Y", "Z"])?, 1.0);
        let normal = triples(&find_pass(passes, &ch, &["Normal"], &["X", "Y", "Z"])?, 1.0);
        let mut normal = normal;
        let index = find_pass(passes, &ch, &["IndexOB", "Object Index"], &["X"])?[0];
        // A pixel on an object's silhouette averages the samples of both sides (the passes are
        // not point-sampled): its normal is shorter than 1. It stays paint, with its normal
        // normalised, marked EDGE so that comparisons can leave it out.
        let mask: Vec<f32> = index
            .iter()
            .zip(normal.iter_mut())
            .map(|(&i, n)| {
                if (i - meta.paint_index as f32).abs() >= 0.5 {
                    return 0.0;
                }
                let len = (n[0] * n[0] + n[1] * n[1] + n[2] * n[2]).sqrt();
                if !(len > 0.05) {
                    return 0.0; // no usable normal: show the backdrop
                }
                *n = n.map(|v| v / len);
                if len > 0.99 {
                    1.0
                } else {
                    EDGE
                }
            })
            .collect();
        let mut irradiance = Vec::new();
        for k in 0..meta.lights.len() {
            let group = format!("Combined_{}{k}", meta.group_prefix);
            let pass = triples(&find_pass(passes, &ch, &[&group], &["R", "G", "B"])?, PI);
            irradiance.push(pass.iter().zip(&mask).map(|(e, &m)| if m > 0.0 { *e } else { [0.0; 3] }).collect());
        }
        let backdrop = match backdrop {
            Some(b) => {
                let (bw, bh, bch, _) = read_channels(b)?;
                if (bw, bh) != (w, h) {
                    return Err(parse_err(b, format!("{bw}×{bh} pixels, the pass has {w}×{h}")));
                }
                let c = find_pass(b, &bch, &["Combined"], &["R", "G", "B"])?;
                triples(&c, 1.0).into_iter().zip(&mask).map(|(c, &m)| if m > 0.0 { [0.0; 3] } else { c }).collect()
            }
            None => vec![[0.0; 3]; w * h],
        };
        let coverage = mask.iter().map(|&m| if m > 0.0 { 1.0 } else { 0.0 }).collect();
        let g = GBuffer { meta, mask, coverage, position, normal, backdrop, irradiance, env: None };
        g.validate(passes)?;
        Ok(g)
    }

    /// Checks what the shading relies on: finite values and unit normals at paint pixels.
    fn validate(&self, path: &str) -> Result<()> {
        let n = self.meta.width * self.meta.height;
        let sizes_ok = self.mask.len() == n
            && self.coverage.len() == n
            && self.position.len() == n
            && self.normal.len() == n
            && self.backdrop.len() == n
            && self.irradiance.len() == self.meta.lights.len()
            && self.irradiance.iter().all(|v| v.len() == n)
            && self.env.as_ref().is_none_or(|e| e.radiance.len() == e.widths.len() && e.radiance.iter().all(|v| v.len() == n));
        if !sizes_ok {
            return Err(parse_err(path, "channels of inconsistent sizes"));
        }
        if let Some(e) = &self.env {
            if let Some(&k) = e.lights.iter().find(|&&k| k >= self.meta.lights.len()) {
                return Err(parse_err(path, format!("flakelab:env_gloss: light {k} of a rig of {}", self.meta.lights.len())));
            }
            if e.widths.is_empty() || !e.widths.windows(2).all(|p| p[0] < p[1]) || !e.widths.iter().all(|w| *w > 0.0 && w.is_finite()) {
                return Err(parse_err(path, "flakelab:env_gloss: the widths must be positive and increasing"));
            }
        }
        for i in 0..n {
            let (x, y) = (i % self.meta.width, i / self.meta.width);
            if !self.backdrop[i].iter().all(|v| v.is_finite()) {
                return Err(parse_err(path, format!("pixel ({x}, {y}): backdrop not finite")));
            }
            if !(0.0..=1.0).contains(&self.coverage[i]) || (self.coverage[i] > 0.0) != (self.mask[i] > 0.0) {
                return Err(parse_err(path, format!("pixel ({x}, {y}): coverage {} with mask {}", self.coverage[i], self.mask[i])));
            }
            if self.mask[i] == 0.0 {
                continue;
            }
            let nn = self.normal[i];
            let len = (nn[0] * nn[0] + nn[1] * nn[1] + nn[2] * nn[2]).sqrt();
            if !self.position[i].iter().all(|v| v.is_finite()) || !(len > 0.5 && len < 1.5) {
                return Err(parse_err(path, format!("pixel ({x}, {y}): position or normal not usable (|n| = {len})")));
            }
            if self.irradiance.iter().any(|l| !l[i].iter().all(|v| v.is_finite() && *v >= 0.0)) {
                return Err(parse_err(path, format!("pixel ({x}, {y}): an irradiance is negative or not finite")));
            }
            if self.env.as_ref().is_some_and(|e| e.radiance.iter().any(|l| !l[i].iter().all(|v| v.is_finite() && *v >= 0.0))) {
                return Err(parse_err(path, format!("pixel ({x}, {y}): the environment's reflection is negative or not finite")));
            }
        }
        Ok(())
    }

    /// Writes the G-buffer as Flakelab's EXR (f32, ZIP), atomically: a reader never sees half a file.
    pub fn write(&self, path: &str) -> Result<()> {
        use exr::prelude::*;
        let (w, h) = (self.meta.width, self.meta.height);
        let mut list: SmallVec<[AnyChannel<FlatSamples>; 4]> = SmallVec::new();
        let mut push = |name: String, v: Vec<f32>| list.push(AnyChannel::new(name.as_str(), FlatSamples::F32(v)));
        push("mask".into(), self.mask.clone());
        push("coverage".into(), self.coverage.clone());
        for (c, axis) in ["X", "Y", "Z"].iter().enumerate() {
            push(format!("P.{axis}"), self.position.iter().map(|p| p[c]).collect());
            push(format!("N.{axis}"), self.normal.iter().map(|p| p[c]).collect());
        }
        for (c, rgb) in ["R", "G", "B"].iter().enumerate() {
            push(format!("backdrop.{rgb}"), self.backdrop.iter().map(|p| p[c]).collect());
            for (k, l) in self.irradiance.iter().enumerate() {
                push(format!("E{k:02}.{rgb}"), l.iter().map(|p| p[c]).collect());
            }
            for (k, l) in self.env.iter().flat_map(|e| e.radiance.iter()).enumerate() {
                push(format!("G{k:02}.{rgb}"), l.iter().map(|p| p[c]).collect());
            }
        }
        let mut layer = Layer::new((w, h), LayerAttributes::named("flakelab_gbuffer"), Encoding::FAST_LOSSLESS, AnyChannels::sort(list));
        let meta = ascii_json(&serde_json::to_string(&self.meta).expect("meta serialises"));
        layer.attributes.other.insert(Text::from("flakelab:meta"), AttributeValue::Text(Text::from(meta.as_str())));
        if let Some(e) = &self.env {
            let j = serde_json::to_string(e).expect("env gloss serialises");
            layer.attributes.other.insert(Text::from("flakelab:env_gloss"), AttributeValue::Text(Text::from(j.as_str())));
        }
        crate::atomic::write_with(path, |tmp| {
            Image::from_layer(layer)
                .write()
                .to_file(tmp)
                .map_err(|e| crate::error::Error::Io { path: path.to_string(), reason: format!("writing EXR: {e}") })
        })
    }

    /// Reads a G-buffer written by [`GBuffer::write`]; a missing, truncated or foreign file is an
    /// error naming the file and the reason (the caller rebuilds it).
    pub fn read(path: &str) -> Result<GBuffer> {
        let (w, h, ch, attrs) = read_channels(path)?;
        let ch: HashMap<String, Vec<f32>> =
            ch.into_iter().map(|(k, v)| (k.strip_prefix("flakelab_gbuffer.").map(str::to_string).unwrap_or(k), v)).collect();
        let meta = attrs
            .iter()
            .find(|(k, _)| k == "flakelab:meta")
            .ok_or_else(|| parse_err(path, format!("not a Flakelab G-buffer (no flakelab:meta header; expected {FORMAT})")))?;
        let meta: Meta =
            serde_json::from_str(&meta.1).map_err(|e| parse_err(path, format!("header flakelab:meta: {}", shorten(&e.to_string()))))?;
        meta.validate(path)?;
        if (w, h) != (meta.width, meta.height) {
            return Err(parse_err(path, format!("{w}×{h} pixels, its header says {}×{}", meta.width, meta.height)));
        }
        let get = |name: &str| ch.get(name).ok_or_else(|| parse_err(path, format!("missing channel {name}")));
        let tri = |p: &str| -> Result<Vec<[f32; 3]>> {
            let names: Vec<String> = if p.starts_with('E') || p.starts_with('G') || p == "backdrop" {
                ["R", "G", "B"].iter().map(|c| format!("{p}.{c}")).collect()
            } else {
                ["X", "Y", "Z"].iter().map(|c| format!("{p}.{c}")).collect()
            };
            let v = [get(&names[0])?, get(&names[1])?, get(&names[2])?];
            Ok(triples(&v, 1.0))
        };
        let irradiance = (0..meta.lights.len()).map(|k| tri(&format!("E{k:02}"))).collect::<Result<Vec<_>>>()?;
        let mask = get("mask")?.clone();
        let coverage = if meta.format == FORMAT_1 {
            mask.iter().map(|&m| if m > 0.0 { 1.0 } else { 0.0 }).collect()
        } else {
            get("coverage")?.clone()
        };
        let env = match attrs.iter().find(|(k, _)| k == "flakelab:env_gloss") {
            None => None,
            Some((_, j)) => {
                let mut e: EnvGloss = serde_json::from_str(j)
                    .map_err(|e| parse_err(path, format!("header flakelab:env_gloss: {}", shorten(&e.to_string()))))?;
                if e.widths.len() > 64 {
                    return Err(parse_err(path, format!("header flakelab:env_gloss: {} widths (at most 64)", e.widths.len())));
                }
                e.radiance = (0..e.widths.len()).map(|k| tri(&format!("G{k:02}"))).collect::<Result<Vec<_>>>()?;
                Some(e)
            }
        };
        let g = GBuffer { mask, coverage, position: tri("P")?, normal: tri("N")?, backdrop: tri("backdrop")?, irradiance, env, meta };
        g.validate(path)?;
        Ok(g)
    }

    /// [`GBuffer::read`], and stale unless it was made for `scene_key` (the scene's digest now).
    pub fn read_for(path: &str, scene_key: &str) -> Result<GBuffer> {
        let g = GBuffer::read(path)?;
        if g.meta.scene_key != scene_key {
            return Err(parse_err(
                path,
                format!("stale: made for scene {}, the scene is now {}", excerpt(&g.meta.scene_key), excerpt(scene_key)),
            ));
        }
        Ok(g)
    }

    /// Bytes of the pixel data in memory.
    pub fn memory_bytes(&self) -> usize {
        let n = self.meta.width * self.meta.height;
        n * 4 * (2 + 3 + 3 + 3 + 3 * self.irradiance.len() + 3 * self.env.as_ref().map_or(0, |e| e.radiance.len()))
    }
}

impl Meta {
    pub(crate) fn validate(&self, path: &str) -> Result<()> {
        if self.format != FORMAT && self.format != FORMAT_1 {
            return Err(parse_err(path, format!("format '{}', expected {FORMAT:?} (or {FORMAT_1:?})", excerpt(&self.format))));
        }
        if self.width == 0 || self.height == 0 || self.width.checked_mul(self.height).is_none_or(|n| n > MAX_PIXELS) {
            return Err(parse_err(path, format!("image size {}×{} out of range", self.width, self.height)));
        }
        let unit = |v: &[f64; 3]| v.iter().all(|x| x.is_finite()) && ((v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt() - 1.0).abs() < 1e-3;
        let finite = |v: &[f64; 3]| v.iter().all(|x| x.is_finite());
        if !finite(&self.camera.position)
            || !unit(&self.camera.forward)
            || !(self.camera.pixel_scale > 0.0 && self.camera.pixel_scale.is_finite())
        {
            return Err(parse_err(path, "camera: position, unit forward vector and a positive pixel scale needed"));
        }
        for l in &self.lights {
            let ok = match l {
                Light::Point { position, radius, .. } => finite(position) && *radius >= 0.0 && radius.is_finite(),
                Light::Area { position, normal, area, .. } => finite(position) && unit(normal) && *area >= 0.0 && area.is_finite(),
                Light::Sun { direction, angle, .. } => unit(direction) && *angle >= 0.0 && *angle < std::f64::consts::PI,
            };
            if !ok {
                return Err(parse_err(path, format!("light '{}': position/direction/size not valid", excerpt(l.name()))));
            }
        }
        Ok(())
    }
}

/// JSON with every non-ASCII character escaped (EXR text attributes are bytes).
fn ascii_json(s: &str) -> String {
    let mut out = String::with_capacity(s.len());
    for c in s.chars() {
        if c.is_ascii() {
            out.push(c);
        } else {
            let mut buf = [0u16; 2];
            for u in c.encode_utf16(&mut buf) {
                out.push_str(&format!("\\u{:04x}", u));
            }
        }
    }
    out
}

#[cfg(test)]
mod tests;
