//! Flakelab's fuzz harness, on stable Rust: for each parser of the core (see [`targets`]), a
//! deterministic mutation loop over seeds ([`mutate`]) that runs every input under
//! `catch_unwind`, times it, bounds what it allocates ([`alloc`]) and checks that every error
//! message it produces is short. An input that panics, hangs, over-allocates or gets a long
//! message is written to the findings folder. README "Fuzzing" says how to run it.

pub mod alloc;
pub mod mutate;
pub mod targets;

use flakelab_core::random::SplitMix64;
use std::collections::HashSet;
use std::panic::{self, AssertUnwindSafe};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Mutex, Once};
use std::time::{Duration, Instant};
use targets::{Outcome, Target};

/// The longest error message an input may get, in characters.
pub const MAX_MESSAGE: usize = 300;
/// An input that takes longer is a hang (finding); one still running after [`STUCK`] ends the run.
pub const HANG: Duration = Duration::from_secs(1);
pub const STUCK: Duration = Duration::from_secs(10);

/// What went wrong with one input.
#[derive(Debug, Clone, PartialEq)]
pub enum Failure {
    Panic(String),
    Hang(Duration),
    LongMessage(usize, String),
    Alloc(String),
}

impl Failure {
    pub fn kind(&self) -> &'static str {
        match self {
            Failure::Panic(_) => "panic",
            Failure::Hang(_) => "hang",
            Failure::LongMessage(..) => "long-message",
            Failure::Alloc(_) => "alloc",
        }
    }

    /// One line, short.
    pub fn line(&self) -> String {
        match self {
            Failure::Panic(m) => format!("panic: {}", cut(m, 200)),
            Failure::Hang(d) => format!("hang: {:.2} s for one input (bound {} s)", d.as_secs_f64(), HANG.as_secs()),
            Failure::LongMessage(n, m) => format!("a {n}-character error message (bound {MAX_MESSAGE}): {}…", cut(m, 120)),
            Failure::Alloc(m) => format!("allocation: {m}"),
        }
    }

    /// What makes two failures the same bug: the panic's location, the message's skeleton.
    fn key(&self) -> String {
        match self {
            Failure::Panic(m) => format!("panic {}", m.rsplit_once(" at ").map_or(m.as_str(), |(_, at)| at)),
            Failure::Hang(_) => "hang".into(),
            Failure::LongMessage(_, m) => format!("long {}", reason_key(m)),
            Failure::Alloc(m) => format!("alloc {m}"),
        }
    }
}

/// The first `n` characters of `s`, control characters escaped.
pub fn cut(s: &str, n: usize) -> String {
    s.chars().take(n).flat_map(|c| if c.is_control() { c.escape_debug().collect::<Vec<_>>() } else { vec![c] }).collect()
}

/// A message's shape: digit runs folded to one `0`, quoted text dropped, cut short and at an
/// excerpt's `…` (the run's stand-in for coverage: an input that gets a message of a new shape,
/// in its first eight words, joins the corpus).
pub fn skeleton(m: &str) -> String {
    let mut out = String::new();
    let mut last_digit = false;
    let mut quote: Option<char> = None;
    let mut escaped = false;
    for c in m.chars() {
        if c == '…' {
            break; // a cut excerpt: what follows is arbitrary
        }
        if let Some(q) = quote {
            if escaped {
                escaped = false;
            } else if c == '\\' {
                escaped = true;
            } else if c == q {
                quote = None;
                out.push(c);
            }
            continue;
        }
        if matches!(c, '\'' | '"' | '`') {
            quote = Some(c);
            out.push(c);
            continue;
        }
        let d = c.is_ascii_digit();
        if !(d && last_digit) {
            out.push(if d { '0' } else { c });
        }
        last_digit = d;
        if out.len() >= 100 {
            break;
        }
    }
    out
}

/// A message without the file (and line, or byte) it names.
fn without_name(m: &str) -> &str {
    let reason = m.split_once(": ").map_or(m, |(_, r)| r);
    reason.trim_start_matches(|c: char| c.is_ascii_digit()).trim_start_matches(": ")
}

/// The reason of a message in its first three words.
fn reason_key(m: &str) -> String {
    skeleton(without_name(m)).split_whitespace().take(3).collect::<Vec<_>>().join(" ")
}

// ---------------------------------------------------------------- running one input

thread_local! {
    static IN_CHECK: std::cell::Cell<bool> = const { std::cell::Cell::new(false) };
}
static LAST_PANIC: Mutex<Option<String>> = Mutex::new(None);

/// Installs (once) a panic hook that records the message and location of a panic inside
/// [`check`] and leaves every other panic to the hook there was.
pub fn install_panic_hook() {
    static ONCE: Once = Once::new();
    ONCE.call_once(|| {
        let previous = panic::take_hook();
        panic::set_hook(Box::new(move |info| {
            if !IN_CHECK.with(|c| c.get()) {
                return previous(info);
            }
            let payload = info
                .payload()
                .downcast_ref::<&str>()
                .map(|s| s.to_string())
                .or_else(|| info.payload().downcast_ref::<String>().cloned())
                .unwrap_or_else(|| "(no message)".into());
            let at = info.location().map(|l| format!("{}:{}", l.file(), l.line())).unwrap_or_default();
            *LAST_PANIC.lock().unwrap_or_else(|e| e.into_inner()) = Some(format!("{} at {at}", cut(&payload, 400)));
        }));
    });
}

/// The input now running (for the allocation hook and the watchdog) and when it started
/// (nanoseconds since [`epoch`], 0 when none).
pub static CURRENT: Mutex<Option<(&'static str, Arc<Vec<u8>>)>> = Mutex::new(None);
static STARTED: AtomicU64 = AtomicU64::new(0);

fn epoch() -> Instant {
    static E: std::sync::OnceLock<Instant> = std::sync::OnceLock::new();
    *E.get_or_init(Instant::now)
}

/// Runs one input: panics caught, time measured, allocation bounded (where the counting
/// allocator is the global one), messages checked. Returns the outcome (none after a panic) and
/// the failures.
pub fn check(target: &'static Target, input: Arc<Vec<u8>>) -> (Option<Outcome>, Vec<Failure>) {
    install_panic_hook();
    *CURRENT.lock().unwrap_or_else(|e| e.into_inner()) = Some((target.name, input.clone()));
    let t0 = Instant::now();
    STARTED.store((t0 - epoch()).as_nanos().max(1) as u64, Ordering::SeqCst);
    IN_CHECK.with(|c| c.set(true));
    alloc::arm();
    let r = panic::catch_unwind(AssertUnwindSafe(|| (target.run)(&input)));
    alloc::disarm();
    IN_CHECK.with(|c| c.set(false));
    STARTED.store(0, Ordering::SeqCst);
    let dt = t0.elapsed();
    let mut failures = Vec::new();
    let outcome = match r {
        Ok(o) => {
            for m in &o.messages {
                let n = m.chars().count();
                if n > MAX_MESSAGE {
                    failures.push(Failure::LongMessage(n, m.clone()));
                }
            }
            Some(o)
        }
        Err(_) => {
            let m = LAST_PANIC.lock().unwrap_or_else(|e| e.into_inner()).take().unwrap_or_else(|| "(no message)".into());
            failures.push(Failure::Panic(m));
            None
        }
    };
    if dt > HANG {
        failures.push(Failure::Hang(dt));
    }
    (outcome, failures)
}

// ---------------------------------------------------------------- findings

static FINDINGS_DIR: Mutex<Option<PathBuf>> = Mutex::new(None);

/// Where findings go (`rust/fuzz/findings` unless set).
pub fn set_findings_dir(dir: PathBuf) {
    *FINDINGS_DIR.lock().unwrap_or_else(|e| e.into_inner()) = Some(dir);
}

pub fn findings_dir() -> PathBuf {
    FINDINGS_DIR.lock().unwrap_or_else(|e| e.into_inner()).clone().unwrap_or_else(|| Path::new(env!("CARGO_MANIFEST_DIR")).join("findings"))
}

/// The short hash that names an input.
pub fn input_hash(input: &[u8]) -> String {
    flakelab_core::measurement::sha256_hex(input)[..16].to_string()
}

/// Writes `input` to `<findings>/<target>-<hash>` and what happened beside it (`.txt`).
pub fn save_finding(target: &str, input: &[u8], what: &str) -> PathBuf {
    let dir = findings_dir();
    std::fs::create_dir_all(&dir).ok();
    let p = dir.join(format!("{target}-{}", input_hash(input)));
    std::fs::write(&p, input).ok();
    std::fs::write(p.with_extension("txt"), what).ok();
    p
}

/// The allocation hook of the fuzz binary: record the input, say so, exit 1.
pub fn exit_on_trip(t: alloc::Trip) {
    let cur = CURRENT.lock().unwrap_or_else(|e| e.into_inner()).clone();
    let bt = std::backtrace::Backtrace::force_capture();
    let (name, line) = match cur {
        Some((target, input)) => {
            let p = save_finding(target, &input, &format!("{t}\n\n{bt}"));
            (target, format!("allocation: {t} -> {}", p.display()))
        }
        None => ("?", format!("allocation: {t} outside any input")),
    };
    // Straight to the stream: a test harness's captured output is lost at the exit.
    use std::io::Write;
    writeln!(std::io::stderr(), "FAIL {name} {line}").ok();
    std::process::exit(1);
}

/// Starts (once) a thread that ends the run when one input has run for [`STUCK`].
pub fn start_watchdog() {
    static ONCE: Once = Once::new();
    static FIRED: AtomicBool = AtomicBool::new(false);
    ONCE.call_once(|| {
        std::thread::spawn(|| loop {
            std::thread::sleep(Duration::from_millis(100));
            let s = STARTED.load(Ordering::SeqCst);
            if s == 0 {
                continue;
            }
            let ran = (Instant::now() - epoch()).saturating_sub(Duration::from_nanos(s));
            if ran > STUCK && !FIRED.swap(true, Ordering::SeqCst) {
                let cur = CURRENT.lock().unwrap_or_else(|e| e.into_inner()).clone();
                if let Some((target, input)) = cur {
                    let p = save_finding(target, &input, &format!("still running after {} s", STUCK.as_secs()));
                    use std::io::Write;
                    writeln!(std::io::stderr(), "FAIL {target} hang: still running after {} s -> {}", STUCK.as_secs(), p.display()).ok();
                }
                std::process::exit(1);
            }
        });
    });
}

// ---------------------------------------------------------------- seeds and the loop

/// The regression seeds kept for a target: `rust/fuzz/seeds/<target>/*`.
pub fn seeds_dir(target: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("seeds").join(target)
}

/// The files of a folder, in name order (none if it does not exist).
pub fn read_dir_sorted(dir: &Path) -> Vec<(PathBuf, Vec<u8>)> {
    let mut paths: Vec<PathBuf> =
        std::fs::read_dir(dir).map(|rd| rd.filter_map(|e| e.ok()).map(|e| e.path()).filter(|p| p.is_file()).collect()).unwrap_or_default();
    paths.sort();
    paths.into_iter().filter_map(|p| std::fs::read(&p).ok().map(|b| (p, b))).collect()
}

#[derive(Debug, Clone)]
pub struct Config {
    pub seed: u64,
    pub seconds: f64,
    /// Stop after this many inputs (mutated, besides the seeds) even before the time is up.
    pub runs: Option<u64>,
    /// Extra seeds read from `<corpus>/<target>/`, and where new inputs are kept.
    pub corpus: Option<PathBuf>,
    /// Print each new message shape (what grows the corpus).
    pub verbose: bool,
}

#[derive(Debug, Default)]
pub struct Report {
    pub inputs: u64,
    pub parsed: u64,
    pub errors: u64,
    pub distinct_messages: usize,
    pub corpus: usize,
    pub seconds: f64,
    /// Each distinct failure once: the line and the finding's file.
    pub failures: Vec<(Failure, PathBuf)>,
}

/// The in-memory corpus stops growing here.
const MAX_CORPUS: usize = 4096;

fn name_hash(s: &str) -> u64 {
    s.bytes().fold(0xcbf2_9ce4_8422_2325u64, |h, b| (h ^ b as u64).wrapping_mul(0x0100_0000_01b3))
}

/// Fuzzes one target: the seeds as they are, then mutated inputs until the time or the run count
/// is up. An input whose outcome has a message of a shape not seen before joins the corpus.
pub fn fuzz(target: &'static Target, cfg: &Config, mut on_failure: impl FnMut(&Failure, &Path)) -> Report {
    let mut corpus: Vec<Vec<u8>> = (target.seeds)();
    corpus.extend(read_dir_sorted(&seeds_dir(target.name)).into_iter().map(|(_, b)| b));
    if let Some(dir) = &cfg.corpus {
        corpus.extend(read_dir_sorted(&dir.join(target.name)).into_iter().map(|(_, b)| b));
    }
    let n_seeds = corpus.len();
    let mut m = mutate::Mutator { rng: SplitMix64(cfg.seed ^ name_hash(target.name)), max_len: target.max_len, dict: target.dict };
    let mut seen_shapes: HashSet<String> = HashSet::new();
    let mut seen_failures: HashSet<String> = HashSet::new();
    let mut report = Report::default();
    let t0 = Instant::now();
    let deadline = t0 + Duration::from_secs_f64(cfg.seconds.max(0.0));
    let mut k: u64 = 0;
    loop {
        let input = if (k as usize) < n_seeds {
            corpus[k as usize].clone()
        } else {
            let mutated = k - n_seeds as u64;
            if cfg.runs.is_some_and(|r| mutated >= r) || (cfg.runs.is_none() && Instant::now() >= deadline) {
                break;
            }
            let mut a = m.below(corpus.len());
            if (target.heavy)(&corpus[a]) && m.below(8) != 0 {
                a = m.below(corpus.len());
            }
            let b = m.below(corpus.len());
            m.mutate(&corpus[a], &corpus[b])
        };
        k += 1;
        let input = Arc::new(input);
        let (outcome, failures) = check(target, input.clone());
        report.inputs += 1;
        let mut shapes = Vec::new();
        if let Some(o) = &outcome {
            report.parsed += o.parsed as u64;
            report.errors += o.messages.len() as u64;
            shapes.extend(o.messages.iter().map(|s| skeleton(without_name(s)).split_whitespace().take(8).collect::<Vec<_>>().join(" ")));
            if o.parsed > 0 {
                shapes.push(format!("ok {}", o.parsed));
            }
        }
        let mut new = false;
        for s in shapes {
            if cfg.verbose && !seen_shapes.contains(&s) {
                println!("{} new: {}", target.name, cut(&s, 160));
            }
            new |= seen_shapes.insert(s);
        }
        if new && input.len() <= target.max_len && corpus.len() < MAX_CORPUS && (k as usize) > n_seeds {
            corpus.push(input.to_vec());
            if let Some(dir) = &cfg.corpus {
                let d = dir.join(target.name);
                std::fs::create_dir_all(&d).ok();
                std::fs::write(d.join(input_hash(&input)), &*input).ok();
            }
        }
        for f in failures {
            if seen_failures.insert(f.key()) {
                let what = match &f {
                    Failure::LongMessage(_, m) => format!("{}\n\nthe message's first 2000 characters:\n{}", f.line(), cut(m, 2000)),
                    _ => f.line(),
                };
                let p = save_finding(target.name, &input, &what);
                on_failure(&f, &p);
                report.failures.push((f, p));
            }
        }
    }
    report.distinct_messages = seen_shapes.len();
    report.corpus = corpus.len();
    report.seconds = t0.elapsed().as_secs_f64();
    report
}

#[cfg(test)]
mod tests {
    use super::*;

    fn no_seeds() -> Vec<Vec<u8>> {
        vec![b"1".to_vec()]
    }

    fn faulty(input: &[u8]) -> Outcome {
        match input.first() {
            Some(b'p') => panic!("a planted panic"),
            Some(b'l') => Outcome { parsed: 0, messages: vec!["x".repeat(MAX_MESSAGE + 1)] },
            Some(b's') => {
                std::thread::sleep(HANG + Duration::from_millis(50));
                Outcome::default()
            }
            _ => Outcome { parsed: 1, messages: vec!["fine".into()] },
        }
    }

    static FAULTY: Target = Target { name: "faulty", about: "", max_len: 16, dict: &[], seeds: no_seeds, run: faulty, heavy: |_| false };

    #[test]
    fn panics_long_messages_and_hangs_are_failures() {
        let run = |s: &[u8]| check(&FAULTY, Arc::new(s.to_vec()));
        let (o, f) = run(b"ok");
        assert!(f.is_empty() && o.is_some_and(|o| o.parsed == 1));
        let (o, f) = run(b"panic");
        assert!(o.is_none());
        assert!(matches!(&f[..], [Failure::Panic(m)] if m.starts_with("a planted panic at ") && m.contains("lib.rs")), "{f:?}");
        let (_, f) = run(b"long");
        assert!(matches!(&f[..], [Failure::LongMessage(n, _)] if *n == MAX_MESSAGE + 1), "{f:?}");
        let (_, f) = run(b"slow");
        assert!(matches!(&f[..], [Failure::Hang(d)] if *d > HANG), "{f:?}");
    }

    #[test]
    fn the_mutator_is_deterministic() {
        let make = || {
            let mut m = mutate::Mutator { rng: SplitMix64(7), max_len: 256, dict: &["word"] };
            (0..200).map(|_| m.mutate(b"sigma_deg,theta_deg\n30,0,1.5\n", b"other,1,2\n")).collect::<Vec<_>>()
        };
        let a = make();
        assert_eq!(a, make());
        assert!(a.iter().collect::<HashSet<_>>().len() > 150, "the inputs differ");
    }

    #[test]
    fn shapes_fold_numbers_and_quotes() {
        assert_eq!(skeleton("m.csv:12: column g: not a number: 'x1'"), "m.csv:0: column g: not a number: ''");
        assert_eq!(skeleton("a 'q\\'uoted' b `c…"), "a '' b `");
        assert_eq!(reason_key("/tmp/x.csv:2: phi_deg = -1000 is outside"), "phi_deg = -0");
    }
}
