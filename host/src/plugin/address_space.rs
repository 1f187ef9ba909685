//! The process's address-space limit (`ulimit -v`) and what a run needs of it. Besides each
//! plugin's linear memory (sized to the limit by the runtime), the GP's matrix kernels (faer's
//! gemm) keep two packing buffers the size of the L3 cache per thread, allocated on first use:
//! under a limit too small for them the allocation fails and Rust aborts the process ("memory
//! allocation of 67108864 bytes failed"), which no error handling can catch. The runtime checks
//! the limit first and refuses with the numbers instead.

/// The process's address-space limit in bytes, if there is one (Linux).
pub fn limit() -> Option<u64> {
    let text = std::fs::read_to_string("/proc/self/limits").ok()?;
    let line = text.lines().find(|l| l.starts_with("Max address space"))?;
    let soft = line["Max address space".len()..]
        .split_whitespace()
        .next()?;
    soft.parse().ok()
}

/// The L3 cache's size in bytes (Linux's sysfs), else 32 MiB.
fn l3_bytes() -> u64 {
    std::fs::read_to_string("/sys/devices/system/cpu/cpu0/cache/index3/size")
        .ok()
        .and_then(|s| {
            let s = s.trim();
            let (num, mult) = match s.strip_suffix('K') {
                Some(n) => (n, 1u64 << 10),
                None => match s.strip_suffix('M') {
                    Some(n) => (n, 1 << 20),
                    None => (s, 1),
                },
            };
            num.parse::<u64>().ok().map(|n| n * mult)
        })
        .unwrap_or(32 << 20)
}

/// What the matrix kernels reserve: two L3-sized buffers per thread (rayon's and this one).
pub fn kernel_reserve() -> u64 {
    2 * l3_bytes() * (rayon::current_num_threads() as u64 + 1)
}

/// The least address space a run needs: the kernels' buffers and 256 MiB for the executable,
/// the compiled components and the sandbox's smallest memories.
pub fn needed() -> u64 {
    kernel_reserve() + (256 << 20)
}

/// Refuse a limit below [`needed`], with the numbers and the way out.
pub fn check() -> Result<(), String> {
    match limit() {
        Some(l) if l < needed() => Err(format!(
            "the address-space limit (ulimit -v {} KiB) is below the {} MiB pilco-host needs: the GP's matrix kernels keep {} MiB of buffers (twice the L3 cache per thread, {} threads), the plugins' sandboxes and the program the rest; raise it (ulimit -v {}) or run on fewer threads (RAYON_NUM_THREADS=1)",
            l >> 10,
            needed() >> 20,
            kernel_reserve() >> 20,
            rayon::current_num_threads() + 1,
            needed() >> 10
        )),
        _ => Ok(()),
    }
}
