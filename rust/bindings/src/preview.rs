//! The exact preview (core `preview`): G-buffer conversion, the environment's directions, and a
//! loaded view that shades any paint.

use crate::errors::{self, guarded, to_py};
use flakelab_core::design::Attribute;
use flakelab_core::paint::Paint;
use flakelab_core::preview::gbuffer::{GBuffer, Meta};
use flakelab_core::preview::trace;
use flakelab_core::preview::{self as core, envmap, FrameOptions};
use pyo3::buffer::PyBuffer;
use pyo3::prelude::*;
use pyo3::types::PyBytes;

fn paint(text: &str) -> PyResult<Paint> {
    Paint::from_json(text, "<paint>").map_err(to_py)
}

/// Converts Blender's pass EXR (and the view's ordinary render as the backdrop) into Flakelab's
/// G-buffer file at `out`, atomically. Returns a JSON summary (size, paint pixels, lights).
#[pyfunction]
#[pyo3(signature = (passes, meta_json, out, backdrop=None))]
pub fn gbuffer_from_blender(py: Python<'_>, passes: String, meta_json: String, out: String, backdrop: Option<String>) -> PyResult<String> {
    guarded(py, || {
        let g = GBuffer::from_blender(&passes, backdrop.as_deref(), &meta_json)?;
        g.write(&out)?;
        let paint_pixels = g.mask.iter().filter(|&&m| m > 0.0).count();
        Ok(serde_json::json!({"width": g.meta.width, "height": g.meta.height, "paint_pixels": paint_pixels, "lights": g.meta.lights.len(), "bytes": g.memory_bytes()}).to_string())
    })?
    .map_err(to_py)
}

fn floats<'py>(py: Python<'py>, what: &str, obj: &Bound<'py, PyAny>) -> PyResult<Vec<f32>> {
    PyBuffer::<f32>::get(obj)
        .map_err(|e| errors::ParameterError::new_err(format!("{what}: {e} (expected a buffer of float32)")))?
        .to_vec(py)
}

/// Traces a view's G-buffer in the core (`preview::trace`) and writes it at `out`, atomically:
/// `vertices` and `normals` float32, nine per triangle (world space), `objects` uint32, one per
/// triangle; `setup_json` the tracer's scene (camera frame, light sources, surfaces, world);
/// `environment` the world's image (float32, bottom row first) or None. Returns the same JSON
/// summary as `gbuffer_from_blender`.
#[pyfunction]
#[pyo3(signature = (vertices, normals, objects, setup_json, meta_json, out, environment=None, env_width=0, env_height=0, env_channels=0))]
#[allow(clippy::too_many_arguments)]
pub fn gbuffer_trace(
    py: Python<'_>,
    vertices: &Bound<'_, PyAny>,
    normals: &Bound<'_, PyAny>,
    objects: &Bound<'_, PyAny>,
    setup_json: String,
    meta_json: String,
    out: String,
    environment: Option<&Bound<'_, PyAny>>,
    env_width: usize,
    env_height: usize,
    env_channels: usize,
) -> PyResult<String> {
    let v = floats(py, "vertices", vertices)?;
    let n = floats(py, "normals", normals)?;
    let o = PyBuffer::<u32>::get(objects)
        .map_err(|e| errors::ParameterError::new_err(format!("objects: {e} (expected a buffer of uint32)")))?
        .to_vec(py)?;
    let env = environment.map(|e| floats(py, "environment", e)).transpose()?;
    let triples = |f: &[f32]| f.chunks_exact(3).map(|c| [c[0], c[1], c[2]]).collect::<Vec<[f32; 3]>>();
    let (v, n) = (triples(&v), triples(&n));
    guarded(py, || {
        let setup: trace::Setup =
            serde_json::from_str(&setup_json).map_err(|e| flakelab_core::error::Error::param("trace setup", f64::NAN, e.to_string()))?;
        let meta: Meta =
            serde_json::from_str(&meta_json).map_err(|e| flakelab_core::error::Error::param("g-buffer meta", f64::NAN, e.to_string()))?;
        let env = env.as_deref().map(|p| trace::Environment { pixels: p, width: env_width, height: env_height, channels: env_channels });
        let g = trace::trace(meta, &setup, &v, &n, &o, env, 0)?;
        g.write(&out)?;
        let paint_pixels = g.mask.iter().filter(|&&m| m > 0.0).count();
        Ok(serde_json::json!({"width": g.meta.width, "height": g.meta.height, "paint_pixels": paint_pixels, "lights": g.meta.lights.len(), "bytes": g.memory_bytes()}).to_string())
    })?
    .map_err(to_py)
}

/// A G-buffer file's content: (its header as JSON, {channel: float32 bytes, top row first}),
/// the channels as the file names them (`mask`, `coverage`, `P.X`, …, `E00.R`, …).
#[pyfunction]
pub fn gbuffer_read<'py>(py: Python<'py>, path: String) -> PyResult<(String, Bound<'py, pyo3::types::PyDict>)> {
    let g = guarded(py, || GBuffer::read(&path))?.map_err(to_py)?;
    let d = pyo3::types::PyDict::new(py);
    let bytes = |v: &[f32]| v.iter().flat_map(|x| x.to_le_bytes()).collect::<Vec<u8>>();
    d.set_item("mask", PyBytes::new(py, &bytes(&g.mask)))?;
    d.set_item("coverage", PyBytes::new(py, &bytes(&g.coverage)))?;
    let put =
        |name: String, v: &[[f32; 3]], c: usize| d.set_item(name, PyBytes::new(py, &bytes(&v.iter().map(|p| p[c]).collect::<Vec<f32>>())));
    for (c, axis) in ["X", "Y", "Z"].iter().enumerate() {
        put(format!("P.{axis}"), &g.position, c)?;
        put(format!("N.{axis}"), &g.normal, c)?;
    }
    for (c, rgb) in ["R", "G", "B"].iter().enumerate() {
        put(format!("backdrop.{rgb}"), &g.backdrop, c)?;
        for (k, l) in g.irradiance.iter().enumerate() {
            put(format!("E{k:02}.{rgb}"), l, c)?;
        }
    }
    Ok((serde_json::to_string(&g.meta).unwrap_or_default(), d))
}

/// The scene key a G-buffer file was made for (reads the whole file: a damaged one fails here).
#[pyfunction]
pub fn gbuffer_key(py: Python<'_>, path: String) -> PyResult<String> {
    guarded(py, || GBuffer::read(&path).map(|g| g.meta.scene_key))?.map_err(to_py)
}

/// Median cut of an equirectangular environment (float32 buffer, bottom row first, 3 or 4
/// channels) into `k` distant lights; JSON list of {direction, irradiance, solid_angle}.
#[pyfunction]
pub fn env_lights(py: Python<'_>, pixels: &Bound<'_, PyAny>, width: usize, height: usize, channels: usize, k: usize) -> PyResult<String> {
    let buf = PyBuffer::<f32>::get(pixels)
        .map_err(|e| errors::ParameterError::new_err(format!("environment pixels: {e} (expected a buffer of float32)")))?;
    let v = buf.to_vec(py)?;
    guarded(py, || envmap::median_cut(&v, width, height, channels, k).map(|l| serde_json::to_string(&l).unwrap_or_default()))?
        .map_err(to_py)
}

/// The irradiance (luminance) an equirectangular environment gives an upward-facing surface
/// (float32 buffer, bottom row first, 3 or 4 channels).
#[pyfunction]
pub fn upward_irradiance(py: Python<'_>, pixels: &Bound<'_, PyAny>, width: usize, height: usize, channels: usize) -> PyResult<f64> {
    let buf = PyBuffer::<f32>::get(pixels)
        .map_err(|e| errors::ParameterError::new_err(format!("environment pixels: {e} (expected a buffer of float32)")))?;
    let v = buf.to_vec(py)?;
    guarded(py, || envmap::upward_irradiance(&v, width, height, channels))?.map_err(to_py)
}

/// A predefined view loaded from its G-buffer file, ready to shade paints.
#[pyclass(module = "flakelab._native")]
pub struct Preview {
    inner: core::Preview,
    key: String,
}

#[pymethods]
impl Preview {
    /// Loads `path`; with `scene_key`, a file made for another scene state is refused as stale.
    #[new]
    #[pyo3(signature = (path, scene_key=None))]
    fn new(py: Python<'_>, path: String, scene_key: Option<String>) -> PyResult<Preview> {
        guarded(py, || {
            let g = match &scene_key {
                Some(k) => GBuffer::read_for(&path, k)?,
                None => GBuffer::read(&path)?,
            };
            Ok(Preview { inner: core::Preview::new(&g), key: g.meta.scene_key })
        })?
        .map_err(to_py)
    }

    #[getter]
    fn width(&self) -> usize {
        self.inner.width
    }
    #[getter]
    fn height(&self) -> usize {
        self.inner.height
    }
    #[getter]
    fn scene_key(&self) -> String {
        self.key.clone()
    }
    #[getter]
    fn paint_pixels(&self) -> usize {
        self.inner.paint_pixels()
    }
    /// Bytes the loaded view holds in memory.
    #[getter]
    fn memory_bytes(&self) -> usize {
        self.inner.memory_bytes()
    }

    /// The paint mask, float32 bytes, top row first: 1 paint, 0.5 a silhouette pixel, 0 backdrop.
    fn mask<'py>(&self, py: Python<'py>) -> Bound<'py, PyBytes> {
        let m = self.inner.mask();
        PyBytes::new(py, &m.iter().flat_map(|v| v.to_le_bytes()).collect::<Vec<u8>>())
    }

    /// Shades the view with a paint (JSON text): linear RGBA float32 bytes, top row first, or
    /// bottom row first with `bottom_up` (Blender's `Image.pixels`).
    #[pyo3(signature = (paint_json, sparkle=false, bottom_up=false, threads=0))]
    fn shade_linear<'py>(
        &mut self,
        py: Python<'py>,
        paint_json: &str,
        sparkle: bool,
        bottom_up: bool,
        threads: usize,
    ) -> PyResult<Bound<'py, PyBytes>> {
        let p = paint(paint_json)?;
        let opts = options(&p, sparkle, threads);
        let (w, h) = (self.inner.width, self.inner.height);
        let inner = &mut self.inner;
        let bytes = guarded(py, || {
            let px = inner.shade(&p.effective, opts);
            let mut out = Vec::with_capacity(px.len() * 4);
            for y in 0..h {
                let row = if bottom_up { h - 1 - y } else { y };
                for v in &px[row * w * 4..(row + 1) * w * 4] {
                    out.extend_from_slice(&v.to_le_bytes());
                }
            }
            out
        })?;
        Ok(PyBytes::new(py, &bytes))
    }

    /// Shades and applies Blender's Standard view transform: RGBA 8-bit bytes, top row first.
    #[pyo3(signature = (paint_json, sparkle=false, exposure=0.0, threads=0))]
    fn shade_rgba8<'py>(
        &mut self,
        py: Python<'py>,
        paint_json: &str,
        sparkle: bool,
        exposure: f64,
        threads: usize,
    ) -> PyResult<Bound<'py, PyBytes>> {
        let p = paint(paint_json)?;
        let opts = options(&p, sparkle, threads);
        let inner = &mut self.inner;
        let bytes = guarded(py, || inner.shade_rgba8(&p.effective, opts, exposure).to_vec())?;
        Ok(PyBytes::new(py, &bytes))
    }

    /// Shades and writes a PNG (Standard view transform), atomically.
    #[pyo3(signature = (paint_json, path, sparkle=false, exposure=0.0))]
    fn write_png(&mut self, py: Python<'_>, paint_json: &str, path: String, sparkle: bool, exposure: f64) -> PyResult<()> {
        let p = paint(paint_json)?;
        let opts = options(&p, sparkle, 0);
        let (w, h) = (self.inner.width, self.inner.height);
        let inner = &mut self.inner;
        guarded(py, || {
            let px: Vec<[u8; 3]> = inner.shade_rgba8(&p.effective, opts, exposure).chunks_exact(4).map(|c| [c[0], c[1], c[2]]).collect();
            flakelab_core::plot::write_png(&path, w, h, &px)
        })?
        .map_err(to_py)
    }
}

/// Blender's Standard view transform of linear values (float32 buffer) to 8-bit codes.
#[pyfunction]
pub fn standard_view_transform<'py>(py: Python<'py>, values: &Bound<'py, PyAny>) -> PyResult<Bound<'py, PyBytes>> {
    let buf =
        PyBuffer::<f32>::get(values).map_err(|e| errors::ParameterError::new_err(format!("values: {e} (expected a buffer of float32)")))?;
    let v = buf.to_vec(py)?;
    let t = flakelab_core::preview::tonemap::standard();
    Ok(PyBytes::new(py, &v.iter().map(|&x| t.encode(x)).collect::<Vec<u8>>()))
}

fn options(p: &Paint, sparkle: bool, threads: usize) -> FrameOptions {
    let density = if sparkle { p.attributes.as_ref().map(|a| a.get(Attribute::SparkleDensity)) } else { None };
    FrameOptions { sparkle_density: density, threads }
}

/// The plain reference shading of a G-buffer file (f64, no widening, no sparkle) with the model
/// (`brdf="model"`) or with the Cycles material's BSDF (`brdf="material"`, the node tree's table
/// read as Cycles reads it): linear RGB float64 bytes, top row first. Tests split the preview's
/// difference from a Cycles render into the material's and the lighting's with it.
#[pyfunction]
#[pyo3(signature = (path, paint_json, brdf="model"))]
pub fn shade_reference<'py>(py: Python<'py>, path: String, paint_json: &str, brdf: &str) -> PyResult<Bound<'py, PyBytes>> {
    let p = paint(paint_json)?;
    if brdf != "model" && brdf != "material" {
        return Err(errors::ParameterError::new_err(format!("unknown brdf '{brdf}' (expected 'model' or 'material')")));
    }
    let material = brdf == "material";
    let bytes = py
        .detach(|| {
            let g = GBuffer::read(&path)?;
            let out = if material {
                let lut = flakelab_core::material::fit_table(&p.effective);
                core::shade_reference(&g, |wi, wo| lut.eval(wi, wo))
            } else {
                core::shade_reference(&g, |wi, wo| p.effective.eval(wi, wo))
            };
            Ok::<_, flakelab_core::Error>(out.iter().flatten().flat_map(|v| v.to_le_bytes()).collect::<Vec<u8>>())
        })
        .map_err(to_py)?;
    Ok(PyBytes::new(py, &bytes))
}
