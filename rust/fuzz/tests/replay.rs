//! Replays every seed of every target (the built-in ones and the regression seeds kept under
//! `rust/fuzz/seeds/<target>/`), then a short deterministic fuzz run per target: no input may
//! panic, hang, allocate more than the bound or get an error message longer than
//! `MAX_MESSAGE` (300) characters. The counting allocator is this test binary's too, so an
//! over-allocation ends the run with the input named (and written to the findings folder).

use flakelab_fuzz::alloc::{self, Counting};
use flakelab_fuzz::targets::{target, TARGETS};
use flakelab_fuzz::{check, fuzz, read_dir_sorted, seeds_dir, Config};
use std::sync::{Arc, Mutex};

#[global_allocator]
static GLOBAL: Counting = Counting;

/// One input at a time: the allocation count and the current input are process-wide.
static SERIAL: Mutex<()> = Mutex::new(());

fn replay(name: &str) -> usize {
    let _one = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    alloc::set_hook(flakelab_fuzz::exit_on_trip);
    let t = target(name).expect("a target");
    let mut inputs: Vec<(String, Vec<u8>)> = (t.seeds)().into_iter().enumerate().map(|(k, b)| (format!("built-in seed {k}"), b)).collect();
    inputs.extend(read_dir_sorted(&seeds_dir(name)).into_iter().map(|(p, b)| (p.display().to_string(), b)));
    let mut bad = Vec::new();
    for (label, bytes) in &inputs {
        // A message over MAX_MESSAGE characters is one of the failures.
        let (_, failures) = check(t, Arc::new(bytes.clone()));
        for f in failures {
            bad.push(format!("{name} {label}: {}", f.line()));
        }
    }
    assert!(alloc::installed(), "the counting allocator is not the global one");
    assert!(bad.is_empty(), "{}", bad.join("\n"));
    // A short run from a fixed seed: the same inputs every time.
    let cfg = Config { seed: 20_250_101, seconds: 0.0, runs: Some(if name == "merl" { 100 } else { 2000 }), corpus: None, verbose: false };
    let r = fuzz(t, &cfg, |_, _| {});
    let lines: Vec<String> = r.failures.iter().map(|(f, p)| format!("{name}: {} -> {}", f.line(), p.display())).collect();
    assert!(lines.is_empty(), "{}", lines.join("\n"));
    inputs.len()
}

#[test]
fn csv() {
    assert!(replay("csv") > 5);
}

#[test]
fn merl() {
    assert!(replay("merl") > 5);
}

#[test]
fn paint() {
    assert!(replay("paint") > 5);
}

#[test]
fn gbuffer() {
    assert!(replay("gbuffer") > 5);
}

#[test]
fn gbuffer_meta() {
    assert!(replay("gbuffer-meta") > 2);
}

#[test]
fn envmap() {
    assert!(replay("envmap") > 4);
}

#[test]
fn set() {
    assert!(replay("set") > 5);
}

#[test]
fn every_target_is_replayed_here() {
    let here = ["csv", "merl", "paint", "gbuffer", "gbuffer-meta", "envmap", "set"];
    for t in TARGETS {
        assert!(here.contains(&t.name), "target {} has no replay test", t.name);
    }
}
