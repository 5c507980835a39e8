//! "No allocation per frame": a counting allocator around the system's, a preview frame after
//! the first (which allocates the workers' buffers) must allocate nothing — on any thread.

use flakelab_core::presets::preset;
use flakelab_core::preview::gbuffer::{Camera, GBuffer, Light, Meta, FORMAT};
use flakelab_core::preview::{FrameOptions, Preview};
use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicUsize, Ordering};

struct Counting;
static ALLOCATIONS: AtomicUsize = AtomicUsize::new(0);

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, l: Layout) -> *mut u8 {
        ALLOCATIONS.fetch_add(1, Ordering::SeqCst);
        unsafe { System.alloc(l) }
    }
    unsafe fn dealloc(&self, p: *mut u8, l: Layout) {
        unsafe { System.dealloc(p, l) }
    }
    unsafe fn realloc(&self, p: *mut u8, l: Layout, n: usize) -> *mut u8 {
        ALLOCATIONS.fetch_add(1, Ordering::SeqCst);
        unsafe { System.realloc(p, l, n) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

#[test]
fn frames_after_the_first_allocate_nothing() {
    let (w, h) = (128, 96);
    let n = w * h;
    let gb = GBuffer {
        meta: Meta {
            format: FORMAT.into(),
            view: "t".into(),
            scene_key: "k".into(),
            width: w,
            height: h,
            camera: Camera { position: [0.0, 0.0, 2.0], forward: [0.0, 0.0, -1.0], ortho: false, pixel_scale: 1e-3 },
            lights: vec![
                Light::Sun { name: "s".into(), direction: [0.0, 0.6, 0.8], angle: 0.1 },
                Light::Area { name: "a".into(), position: [1.0, 0.0, 2.0], normal: [-0.447, 0.0, -0.894], area: 1.0 },
            ],
            paint_index: 1,
            group_prefix: String::new(),
            made_by: "test".into(),
        },
        mask: vec![1.0; n],
        coverage: vec![1.0; n],
        position: (0..n).map(|i| [(i % w) as f32 * 1e-3, (i / w) as f32 * 1e-3, 0.0]).collect(),
        normal: vec![[0.0, 0.0, 1.0]; n],
        backdrop: vec![[0.0; 3]; n],
        irradiance: vec![vec![[1.0; 3]; n]; 2],
        env: None,
    };
    let paint = preset("gold-metallic").unwrap();
    let mut e = paint.effective;
    let mut pv = Preview::new(&gb);
    // The counter counts: the first frame starts the worker and sizes its buffer.
    let start = ALLOCATIONS.load(Ordering::SeqCst);
    pv.shade(&e, FrameOptions { sparkle_density: None, threads: 2 });
    assert!(ALLOCATIONS.load(Ordering::SeqCst) > start, "the counting allocator saw nothing");
    for sparkle in [None, Some(3000.0)] {
        let opts = FrameOptions { sparkle_density: sparkle, threads: 2 };
        pv.shade(&e, opts);
        pv.shade(&e, opts);
        let before = ALLOCATIONS.load(Ordering::SeqCst);
        for k in 0..5 {
            e.w = 0.05 + 0.01 * k as f64; // a slider move
            pv.shade(&e, opts);
        }
        let during = ALLOCATIONS.load(Ordering::SeqCst) - before;
        assert_eq!(during, 0, "{during} allocations in 5 frames (sparkle {sparkle:?})");
    }
}
