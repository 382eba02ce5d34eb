//! What the fuzz targets share: each case runs on a thread of its own with a time limit and a heap
//! limit, so that a panic, a hang or a runaway allocation is a failed case rather than a stuck or
//! killed suite; structured mutations of valid inputs; the case counts.
//!
//! A test binary that uses it installs the counting allocator at its root:
//! `#[global_allocator] static HEAP: fuzz_common::CountingHeap = fuzz_common::CountingHeap;`

#![allow(dead_code)]

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::time::{Duration, Instant};

use proptest::prelude::*;

/// A case's time limit (a debug build on a loaded 2-core machine; cases take milliseconds).
pub const CASE_TIME_LIMIT: Duration = Duration::from_secs(20);
/// A case's heap limit: what its thread may hold allocated at once.
pub const CASE_HEAP_LIMIT: usize = 1 << 30;

thread_local! {
    /// Bytes this thread holds allocated, and the most it held.
    static HELD: Cell<(usize, usize)> = const { Cell::new((0, 0)) };
    /// Whether this thread runs a case (whose heap is limited).
    static LIMITED: Cell<bool> = const { Cell::new(false) };
}

/// The system allocator, counting what each thread holds; a case's thread that would hold more
/// than [`CASE_HEAP_LIMIT`] gets no memory (the process aborts with "memory allocation of N bytes
/// failed": a failed run, instead of a machine out of memory).
pub struct CountingHeap;

unsafe impl GlobalAlloc for CountingHeap {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        let size = layout.size();
        let over = HELD.with(|h| {
            let (held, peak) = h.get();
            let now = held.saturating_add(size);
            if LIMITED.with(Cell::get) && now > CASE_HEAP_LIMIT {
                return true;
            }
            h.set((now, peak.max(now)));
            false
        });
        if over { std::ptr::null_mut() } else { unsafe { System.alloc(layout) } }
    }

    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        HELD.with(|h| {
            let (held, peak) = h.get();
            h.set((held.saturating_sub(layout.size()), peak));
        });
        unsafe { System.dealloc(ptr, layout) }
    }
}

/// What a case did, when it finished in time without a panic.
pub struct Bounded<T> {
    /// Its result.
    pub value: T,
    /// The most heap its thread held, bytes.
    pub peak_heap: usize,
    /// Its wall time.
    pub wall: Duration,
}

/// Run `f` on a thread of its own within [`CASE_TIME_LIMIT`] and [`CASE_HEAP_LIMIT`]; a panic or a
/// hang is an `Err` describing it.
pub fn bounded<T: Send + 'static>(f: impl FnOnce() -> T + Send + 'static) -> Result<Bounded<T>, String> {
    bounded_within(CASE_TIME_LIMIT, f)
}

/// [`bounded`] with another time limit.
pub fn bounded_within<T: Send + 'static>(limit: Duration, f: impl FnOnce() -> T + Send + 'static) -> Result<Bounded<T>, String> {
    let (tx, rx) = std::sync::mpsc::channel();
    let start = Instant::now();
    let worker = std::thread::Builder::new()
        .name("fuzz-case".into())
        .spawn(move || {
            LIMITED.with(|l| l.set(true));
            let value = f();
            let peak_heap = HELD.with(|h| h.get().1);
            let _ = tx.send((value, peak_heap));
        })
        .map_err(|e| format!("cannot start the case's thread: {e}"))?;
    match rx.recv_timeout(limit) {
        Ok((value, peak_heap)) => {
            let _ = worker.join();
            Ok(Bounded { value, peak_heap, wall: start.elapsed() })
        }
        Err(std::sync::mpsc::RecvTimeoutError::Disconnected) => {
            let panic = worker.join().err().map(|p| p.downcast_ref::<String>().cloned().or_else(|| p.downcast_ref::<&str>().map(|s| s.to_string())).unwrap_or_default());
            Err(format!("the case panicked: {}", panic.unwrap_or_default()))
        }
        Err(std::sync::mpsc::RecvTimeoutError::Timeout) => Err(format!("the case ran longer than {limit:?} (a hang)")),
    }
}

/// The number of cases: `PROPTEST_CASES` when set (the nightly run), else `ci` (the CI budget).
pub fn cases(ci: u32) -> u32 {
    std::env::var("PROPTEST_CASES").ok().and_then(|v| v.parse().ok()).unwrap_or(ci)
}

/// A proptest configuration of [`cases`]`(ci)` cases that does not write regression files (a
/// found failure becomes a named test instead). The inputs are the same on every run (CI must not
/// pass or fail by chance) unless `PROPTEST_RNG_SEED` asks for others (a nightly run).
pub fn config(ci: u32) -> ProptestConfig {
    let mut c = ProptestConfig { cases: cases(ci), failure_persistence: None, max_shrink_iters: 256, ..ProptestConfig::default() };
    if std::env::var_os("PROPTEST_RNG_SEED").is_none() {
        c.rng_seed = proptest::test_runner::RngSeed::Fixed(0xCE11_7A1B);
    }
    c
}

/// A value that breaks naive parsers: non-finite, huge, negative, zero, empty, of another type.
pub fn hostile_number() -> impl Strategy<Value = String> {
    prop_oneof![
        Just("nan".to_string()),
        Just("inf".to_string()),
        Just("-inf".to_string()),
        Just("1e308".to_string()),
        Just("-1e308".to_string()),
        Just("1e-320".to_string()),
        Just("0".to_string()),
        Just("-0.0".to_string()),
        Just("-1".to_string()),
        Just("18446744073709551616".to_string()),
        Just("9223372036854775807".to_string()),
        Just("-2147483649".to_string()),
        Just(String::new()),
        Just("1,5".to_string()),
        Just("0x10".to_string()),
        (-1e4f64..1e4).prop_map(|v| format!("{v}")),
        (0u64..100_000).prop_map(|v| v.to_string()),
        "[a-zA-Z<>&\"' ]{0,12}",
    ]
}

/// A byte-level mutation of `bytes`: flip, insert, delete, duplicate a span, or cut the end.
#[derive(Debug, Clone)]
pub enum ByteMutation {
    /// Replace the byte at a fraction of the length.
    Set(f64, u8),
    /// Insert bytes at a fraction of the length.
    Insert(f64, Vec<u8>),
    /// Delete up to n bytes at a fraction of the length.
    Delete(f64, usize),
    /// Copy a span of up to n bytes to another place.
    Duplicate(f64, usize, f64),
    /// Keep only a fraction of the bytes.
    Truncate(f64),
}

/// Any [`ByteMutation`].
pub fn byte_mutation() -> impl Strategy<Value = ByteMutation> {
    prop_oneof![
        (0.0..1.0f64, any::<u8>()).prop_map(|(a, b)| ByteMutation::Set(a, b)),
        (0.0..1.0f64, prop::collection::vec(any::<u8>(), 1..16)).prop_map(|(a, b)| ByteMutation::Insert(a, b)),
        (0.0..1.0f64, 1..64usize).prop_map(|(a, n)| ByteMutation::Delete(a, n)),
        (0.0..1.0f64, 1..256usize, 0.0..1.0f64).prop_map(|(a, n, b)| ByteMutation::Duplicate(a, n, b)),
        (0.0..1.0f64).prop_map(ByteMutation::Truncate),
    ]
}

/// Apply a mutation to `bytes`.
pub fn mutate_bytes(bytes: &mut Vec<u8>, m: &ByteMutation) {
    let at = |f: f64, len: usize| ((f * len as f64) as usize).min(len);
    match m {
        ByteMutation::Set(f, b) => {
            if !bytes.is_empty() {
                let i = at(*f, bytes.len() - 1);
                bytes[i] = *b;
            }
        }
        ByteMutation::Insert(f, ins) => {
            let i = at(*f, bytes.len());
            bytes.splice(i..i, ins.iter().copied());
        }
        ByteMutation::Delete(f, n) => {
            let i = at(*f, bytes.len());
            let end = (i + n).min(bytes.len());
            bytes.drain(i..end);
        }
        ByteMutation::Duplicate(f, n, g) => {
            let i = at(*f, bytes.len());
            let end = (i + n).min(bytes.len());
            let span = bytes[i..end].to_vec();
            let j = at(*g, bytes.len());
            bytes.splice(j..j, span);
        }
        ByteMutation::Truncate(f) => {
            let n = at(*f, bytes.len());
            bytes.truncate(n);
        }
    }
}
