//! `flakelab-fuzz --target NAME|all --seconds S --seed N [--runs N] [--corpus DIR] [--findings DIR]`:
//! fuzzes the core's parsers (README "Fuzzing"). Exits 1, with one line per failure, when an
//! input panicked, hung, allocated more than the bound or got an over-long error message; the
//! input is written to the findings folder (default `rust/fuzz/findings/<target>-<hash>`).

use flakelab_fuzz::alloc::{self, Counting};
use flakelab_fuzz::targets::{target, TARGETS};
use flakelab_fuzz::{fuzz, Config};
use std::path::PathBuf;

#[global_allocator]
static GLOBAL: Counting = Counting;

const USAGE: &str =
    "usage: flakelab-fuzz [--target NAME|all] [--seconds S] [--seed N] [--runs N] [--corpus DIR] [--findings DIR] [--verbose] [--list] [--dump-seeds DIR]";

fn main() {
    let mut names = "all".to_string();
    let mut dump: Option<PathBuf> = None;
    let mut cfg = Config { seed: 1, seconds: 10.0, runs: None, corpus: None, verbose: false };
    let mut args = std::env::args().skip(1);
    let fail = |m: String| -> ! {
        eprintln!("flakelab-fuzz: {m}\n{USAGE}");
        std::process::exit(2)
    };
    while let Some(a) = args.next() {
        let mut value = || args.next().unwrap_or_else(|| fail(format!("{a} needs a value")));
        match a.as_str() {
            "--target" => names = value(),
            "--seconds" => cfg.seconds = value().parse().unwrap_or_else(|_| fail("--seconds takes a number".into())),
            "--seed" => cfg.seed = value().parse().unwrap_or_else(|_| fail("--seed takes an unsigned integer".into())),
            "--runs" => cfg.runs = Some(value().parse().unwrap_or_else(|_| fail("--runs takes an unsigned integer".into()))),
            "--corpus" => cfg.corpus = Some(PathBuf::from(value())),
            "--findings" => flakelab_fuzz::set_findings_dir(PathBuf::from(value())),
            "--verbose" => cfg.verbose = true,
            "--dump-seeds" => dump = Some(PathBuf::from(value())),
            "--list" => {
                for t in TARGETS {
                    println!("{:<13} {}", t.name, t.about);
                }
                return;
            }
            "-h" | "--help" => {
                println!("{USAGE}");
                return;
            }
            _ => fail(format!("unknown argument '{a}'")),
        }
    }
    let chosen: Vec<_> = if names == "all" {
        TARGETS.iter().collect()
    } else {
        names.split(',').map(|n| target(n).unwrap_or_else(|| fail(format!("no target '{n}'")))).collect()
    };
    if let Some(dir) = dump {
        // The built-in seeds as files, `<dir>/<target>/<k>` (to look at, or to start a corpus).
        for t in &chosen {
            let d = dir.join(t.name);
            std::fs::create_dir_all(&d).unwrap_or_else(|e| fail(format!("{}: {e}", d.display())));
            for (k, s) in (t.seeds)().iter().enumerate() {
                std::fs::write(d.join(format!("{k:02}")), s).unwrap_or_else(|e| fail(format!("{}: {e}", d.display())));
            }
        }
        return;
    }
    alloc::set_hook(flakelab_fuzz::exit_on_trip);
    flakelab_fuzz::start_watchdog();
    let mut failures = Vec::new();
    for t in chosen {
        let r = fuzz(t, &cfg, |f, p| eprintln!("FAIL {} {} -> {}", t.name, f.line(), p.display()));
        println!(
            "{:<13} {:>9} inputs in {:>5.1} s ({:>6.0}/s): {} parsed, {} errors ({} message shapes), corpus {}, {} failures",
            t.name,
            r.inputs,
            r.seconds,
            r.inputs as f64 / r.seconds.max(1e-9),
            r.parsed,
            r.errors,
            r.distinct_messages,
            r.corpus,
            r.failures.len()
        );
        failures.extend(r.failures.into_iter().map(|(f, p)| (t.name, f, p)));
    }
    std::fs::remove_dir_all(flakelab_fuzz::targets::scratch_dir()).ok();
    if !failures.is_empty() {
        eprintln!("{} failures:", failures.len());
        for (t, f, p) in &failures {
            eprintln!("FAIL {t} {} -> {}", f.line(), p.display());
        }
        std::process::exit(1);
    }
}
