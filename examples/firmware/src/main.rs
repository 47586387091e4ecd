//! vsa-core's damping law, closed-loop against vsa-core's own plant model, on a bare Cortex-M:
//! the one tick loop (`vsa_core::run::run`) drives the plant-backed `Actuator + Clock`
//! (`vsa_core::device::PlantDevice`), exactly as the CLI drives a simulator or a qbmove bus.
//!
//! The disturbance magnitudes come from the semihosting command line (`SYS_GET_CMDLINE`): the
//! first word is the program name (argv[0]), every later word an ideal impulse in N m s. For
//! each one the firmware runs [`vsa_core::closed_loop::damping_reference`] and prints one line
//! over semihosting:
//!
//! ```text
//! impulse_nms=0.0683 settling_bits=3fec… hash=0123456789abcdef switches=7 steps=5000 peak_bits=… energy_bits=… settling_secs=0.89…
//! ```
//!
//! `settling_bits` is `settling_time_secs.to_bits()` in hex (or `none` when it never settled),
//! `hash` the FNV-1a over the bits of every tick's measured state and command
//! (`vsa_core::closed_loop::TrajectoryHash`), `peak_bits` / `energy_bits` the bits of
//! the peak error and the residual energy: bit patterns, so the host comparison
//! (tests/firmware_qemu.rs) is exact. `settling_secs` is for people only. Then the program exits
//! through semihosting with `EXIT_SUCCESS`; any bad argument, core error, panic or hard fault
//! prints `error: …` and exits with `EXIT_FAILURE` (QEMU's exit status 1), so QEMU never hangs.
//!
//! No allocator is defined: linking this binary proves vsa-core's dependency tree never
//! allocates.

#![no_std]
#![no_main]

use core::fmt::Write;

use cortex_m_rt::{ExceptionFrame, entry, exception};
use cortex_m_semihosting::debug::{self, EXIT_FAILURE, EXIT_SUCCESS};
use cortex_m_semihosting::hio;
use panic_semihosting as _;
use vsa_core::closed_loop::{RunSummary, damping_reference};

/// Room for the whole command line, NUL included.
const CMDLINE_CAP: usize = 1024;

/// Print to the host's stdout; nothing to do if the host is gone.
fn out(args: core::fmt::Arguments<'_>) {
    if let Ok(mut h) = hio::hstdout() {
        let _ = h.write_fmt(args);
    }
}

/// Print `error: …` and end the run with `EXIT_FAILURE`.
fn fail(args: core::fmt::Arguments<'_>) -> ! {
    out(format_args!("error: {args}\n"));
    exit(EXIT_FAILURE)
}

fn exit(status: debug::ExitStatus) -> ! {
    debug::exit(status);
    // Only reached if a debugger resumes the program after the exit request.
    loop {
        cortex_m::asm::bkpt();
    }
}

/// `SYS_GET_CMDLINE` (0x15): the host writes the NUL-terminated command line into `buf` and the
/// length without the NUL into the block's second word. `None` if the host refuses (no
/// semihosting command line, or longer than the buffer).
fn command_line(buf: &mut [u8; CMDLINE_CAP]) -> Option<&[u8]> {
    #[repr(C)]
    struct Block {
        ptr: *mut u8,
        len: usize,
    }
    let mut block = Block {
        ptr: buf.as_mut_ptr(),
        len: buf.len(),
    };
    // SAFETY: GET_CMDLINE takes a pointer to a two-word block {buffer, capacity}; the buffer is
    // valid for `len` writable bytes, and the host writes at most that many (it fails instead).
    // The `bkpt` asm in `syscall1` is not `nomem`, so the compiler assumes `block` and `buf`
    // may have changed.
    let r = unsafe {
        cortex_m_semihosting::syscall1(
            cortex_m_semihosting::nr::GET_CMDLINE,
            &mut block as *mut Block as usize,
        )
    };
    if r != 0 || block.len > buf.len() {
        return None;
    }
    let len = block.len;
    let line = &buf[..len];
    // Some hosts count the terminating NUL; cut the line there either way.
    let end = line.iter().position(|&b| b == 0).unwrap_or(len);
    Some(&line[..end])
}

fn parse_impulse(arg: &str) -> f64 {
    match arg.parse::<f64>() {
        Ok(v) if v.is_finite() => v,
        Ok(_) => fail(format_args!(
            "impulse `{arg}`: not a finite number of N m s"
        )),
        Err(_) => fail(format_args!(
            "impulse `{arg}`: not a number (N m s, e.g. 0.0683)"
        )),
    }
}

fn report(arg: &str, s: &RunSummary) {
    match s.settling_time_secs {
        Some(t) => out(format_args!(
            "impulse_nms={arg} settling_bits={:016x} hash={:016x} switches={} steps={} \
             peak_bits={:016x} energy_bits={:016x} settling_secs={}\n",
            t.to_bits(),
            s.state_hash,
            s.stiffness_switches,
            s.steps,
            s.peak_error_rad.to_bits(),
            s.residual_energy_j.to_bits(),
            t,
        )),
        None => out(format_args!(
            "impulse_nms={arg} settling_bits=none hash={:016x} switches={} steps={} \
             peak_bits={:016x} energy_bits={:016x} settling_secs=none\n",
            s.state_hash,
            s.stiffness_switches,
            s.steps,
            s.peak_error_rad.to_bits(),
            s.residual_energy_j.to_bits(),
        )),
    }
}

#[entry]
fn main() -> ! {
    let mut buf = [0u8; CMDLINE_CAP];
    let Some(line) = command_line(&mut buf) else {
        fail(format_args!(
            "no semihosting command line (run QEMU with -semihosting-config \
             enable=on,target=native,arg=vsa-firmware,arg=<impulse N m s>...)"
        ))
    };
    let Ok(line) = core::str::from_utf8(line) else {
        fail(format_args!("the command line is not UTF-8"))
    };
    // The first word is argv[0], the program name.
    let mut args = line.split_ascii_whitespace().skip(1).peekable();
    if args.peek().is_none() {
        fail(format_args!(
            "no impulse given: usage `vsa-firmware <impulse N m s>...`, e.g. `vsa-firmware 0.0683`"
        ));
    }
    for arg in args {
        let impulse = parse_impulse(arg);
        match damping_reference(impulse) {
            Ok(summary) => report(arg, &summary),
            Err(e) => fail(format_args!("impulse `{arg}`: {e}")),
        }
    }
    exit(EXIT_SUCCESS)
}

#[exception]
unsafe fn HardFault(ef: &ExceptionFrame) -> ! {
    fail(format_args!("hard fault at pc={:#010x}", ef.pc()))
}

#[exception]
unsafe fn DefaultHandler(irqn: i16) {
    fail(format_args!("unexpected exception or interrupt {irqn}"))
}
