//! Times the core's traced pass (`preview::trace`) on a view the add-on dumped
//! (`FLAKELAB_TRACE_DUMP=DIR` while a pass is made: v.bin, n.bin, i.bin, setup.json, meta.json),
//! and the G-buffer file's write. For profiling the tracer alone:
//! cargo run --release --example trace_dump -- DIR
use flakelab_core::preview::gbuffer::Meta;
use flakelab_core::preview::trace;

fn main() {
    let dir = std::env::args().nth(1).expect("folder");
    let f = |n: &str| std::fs::read(format!("{dir}/{n}")).unwrap();
    let floats = |b: Vec<u8>| b.chunks_exact(4).map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]])).collect::<Vec<f32>>();
    let v: Vec<[f32; 3]> = floats(f("v.bin")).chunks_exact(3).map(|c| [c[0], c[1], c[2]]).collect();
    let n: Vec<[f32; 3]> = floats(f("n.bin")).chunks_exact(3).map(|c| [c[0], c[1], c[2]]).collect();
    let i: Vec<u32> = f("i.bin").chunks_exact(4).map(|c| u32::from_le_bytes([c[0], c[1], c[2], c[3]])).collect();
    let setup: trace::Setup = serde_json::from_slice(&f("setup.json")).unwrap();
    let meta: Meta = serde_json::from_slice(&f("meta.json")).unwrap();
    let t = std::time::Instant::now();
    let g = trace::trace(meta, &setup, &v, &n, &i, None, 0).unwrap();
    println!("{}×{}: {:.3} s", g.meta.width, g.meta.height, t.elapsed().as_secs_f64());
    let t = std::time::Instant::now();
    g.write(&format!("{dir}/gbuffer.exr")).unwrap();
    println!("write: {:.3} s", t.elapsed().as_secs_f64());
}
