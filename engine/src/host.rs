//! What the machine a run is on has to give: its available memory, for refusing up front a job
//! that could not fit (instead of aborting in an allocation); and what a run took of it.

/// The memory the system can give a new process without swapping (Linux's `MemAvailable`), bytes;
/// None where it cannot be read.
pub fn available_memory() -> Option<u64> {
    let meminfo = std::fs::read_to_string("/proc/meminfo").ok()?;
    let line = meminfo.lines().find(|l| l.starts_with("MemAvailable:"))?;
    let kib: u64 = line.split_whitespace().nth(1)?.parse().ok()?;
    kib.checked_mul(1024)
}

/// This process's peak resident memory so far, bytes: Linux's `VmHWM`, the high-water mark of
/// the process's own address space (`getrusage`'s figure also counts the parent's memory that a
/// spawned process shared before it ran its program), else `getrusage`'s.
pub fn peak_resident_bytes() -> u64 {
    let from_status = std::fs::read_to_string("/proc/self/status").ok().and_then(|status| {
        let line = status.lines().find(|l| l.starts_with("VmHWM:"))?;
        line.split_whitespace().nth(1)?.parse::<u64>().ok()?.checked_mul(1024)
    });
    from_status.unwrap_or_else(|| {
        // SAFETY: getrusage fills the struct it is given.
        let mut usage: libc::rusage = unsafe { std::mem::zeroed() };
        unsafe { libc::getrusage(libc::RUSAGE_SELF, &mut usage) };
        usage.ru_maxrss as u64 * 1024
    })
}

/// `bytes` as GiB, for messages.
pub fn gib(bytes: u64) -> String {
    format!("{:.1} GiB", bytes as f64 / (1u64 << 30) as f64)
}

/// An error unless `bytes` (None: past u64) fit in the available memory; `what` names the job.
pub fn check_memory(bytes: Option<u64>, what: &str, flag: &str) -> crate::Result<()> {
    let available = available_memory();
    match (bytes, available) {
        (None, _) => Err(crate::Error::TooLarge(format!("{flag}: {what} would need more memory than can be counted"))),
        (Some(b), Some(a)) if b > a => Err(crate::Error::TooLarge(format!(
            "{flag}: {what} would need about {} of memory; this machine has {} available",
            gib(b),
            gib(a)
        ))),
        _ => Ok(()),
    }
}
