//! One `alpha-core` [`Robot`] on a Cortex-M4F: replays the recorded stream embedded in the image
//! (what robot `id` sensed and heard in a host simulation) and logs every decision with defmt
//! over semihosting, in the line format of `alpha_train::robot_stream::decision_line`, so that
//! the host compares it bit for bit. It also logs the cost of each decision (instructions, from
//! SysTick under QEMU's `-icount shift=0`) and, at the end, the stack high-water mark.
//!
//! A typed error (a corrupt blob, a bad stream) is logged and the firmware halts: it ends the
//! QEMU run with a failure status.
#![no_std]
#![no_main]

use core::fmt::Debug;
use core::sync::atomic::{AtomicU32, Ordering};

use alpha_core::robot::{Robot, RobotBuffers};
use alpha_core::stream::read_stream;
use alpha_core::{Blob, FirmwareGrid, Network};
use cortex_m::peripheral::SYST;
use cortex_m::peripheral::syst::SystClkSource;
use cortex_m_rt::{entry, exception};
use cortex_m_semihosting::debug;
use defmt::Debug2Format;
use defmt_semihosting as _;

/// The weight blob (see `build.rs` for which file).
static BLOB: &[u8] = include_bytes!(concat!(env!("OUT_DIR"), "/model.blob"));

/// The recorded robot stream: map, goal, and what the robot sensed and heard each step.
static STREAM: &[u8] = include_bytes!(concat!(env!("OUT_DIR"), "/robot.stream"));

/// Cells of the firmware's largest map (64 × 64): the length of each per-cell buffer.
const CELLS: usize = 64 * 64;

/// SysTick's reload value: its full 24 bits.
const SYST_RELOAD: u32 = 0x00FF_FFFF;

/// Instructions per SysTick tick: the mps2-an386 core clock is 25 MHz (40 ns a tick), and with
/// `-icount shift=0` QEMU runs one instruction per nanosecond of virtual time.
const INSTRUCTIONS_PER_TICK: u64 = 40;

/// The word painted over the free stack before the run, to find the high-water mark after it.
const PAINT: u32 = 0xA5A5_A5A5;

/// Bytes below the stack pointer left unpainted (the painting function's own frame).
const PAINT_MARGIN: usize = 256;

/// SysTick wraps so far (the counter is 24 bits: 0.67 s of virtual time, 16.7 M instructions).
static WRAPS: AtomicU32 = AtomicU32::new(0);

unsafe extern "C" {
    /// cortex-m-rt's end of the static RAM (`.bss` and `.uninit`): the lowest stack address.
    static __sheap: u32;
    /// cortex-m-rt's initial stack pointer: the top of RAM.
    static _stack_start: u32;
}

#[entry]
fn main() -> ! {
    paint_stack();
    let Some(mut peripherals) = cortex_m::Peripherals::take() else {
        halt("the core peripherals", "already taken")
    };
    start_systick(&mut peripherals.SYST);
    let steps = run();
    defmt::println!("done steps {=u32} stack {=u32}", steps, stack_high_water() as u32);
    debug::exit(debug::EXIT_SUCCESS);
    loop {
        cortex_m::asm::wfi();
    }
}

/// Replays the stream and returns the number of steps; halts on the first error.
#[inline(never)]
fn run() -> u32 {
    let blob = match Blob::read(BLOB) {
        Ok(blob) => blob,
        Err(e) => halt("the weight blob", e),
    };
    let network = match Network::new(&blob) {
        Ok(network) => network,
        Err(e) => halt("the network", e),
    };
    let (header, mut reader) = match read_stream(STREAM) {
        Ok(stream) => stream,
        Err(e) => halt("the robot stream", e),
    };
    let grid: FirmwareGrid = match header.grid() {
        Ok(grid) => grid,
        Err(e) => halt("the robot stream's map", e),
    };
    defmt::println!(
        "robot {=u16} map {=u16}x{=u16} nodes {=usize} steps {=u32} blob {=usize} bytes",
        header.id,
        header.height,
        header.width,
        header.nodes.len(),
        header.steps,
        BLOB.len()
    );
    let (mut goal_field, mut agent_field, mut queue) = ([0u16; CELLS], [0u16; CELLS], [0u16; CELLS]);
    let buffers = RobotBuffers {
        goal_field: &mut goal_field,
        agent_field: &mut agent_field,
        queue: &mut queue,
        full_layers: None,
    };
    let config = header.config(blob.precision());
    let mut robot = match Robot::new(&grid, &header.nodes, &network, header.goal, config, buffers) {
        Ok(robot) => robot,
        Err(e) => halt("the robot", e),
    };
    let mut step = 0u32;
    loop {
        let record = match reader.next_step() {
            Ok(Some(record)) => record,
            Ok(None) => return step,
            Err(e) => halt("the robot stream", e),
        };
        let start = now();
        let decision = match robot.step(record.position, &record.sensed, &record.received) {
            Ok(decision) => decision,
            Err(e) => halt("a step", e),
        };
        let instructions = (now() - start) * INSTRUCTIONS_PER_TICK;
        let l = decision.output.logits.map(f32::to_bits);
        defmt::println!(
            "step {=u32} action {=usize} proposed {=usize} vetoed {=bool} logits {=u32} {=u32} {=u32} {=u32} {=u32}",
            step,
            decision.action.index(),
            decision.proposed.index(),
            decision.vetoed,
            l[0],
            l[1],
            l[2],
            l[3],
            l[4]
        );
        defmt::println!(
            "cost step {=u32} instructions {=u64} sensed {=usize} received {=usize}",
            step,
            instructions,
            record.sensed.len(),
            record.received.len()
        );
        step += 1;
    }
}

/// Logs `error` as the reason `what` failed and ends the run with a failure status.
fn halt(what: &str, error: impl Debug) -> ! {
    defmt::error!("halt: {=str}: {}", what, Debug2Format(&error));
    debug::exit(debug::EXIT_FAILURE);
    loop {
        cortex_m::asm::wfi();
    }
}

/// Runs SysTick from the core clock over its full 24 bits, counting wraps in [`SysTick`].
fn start_systick(syst: &mut SYST) {
    syst.set_clock_source(SystClkSource::Core);
    syst.set_reload(SYST_RELOAD);
    syst.clear_current();
    syst.enable_interrupt();
    syst.enable_counter();
}

/// SysTick ticks since [`start_systick`], wraps included.
fn now() -> u64 {
    loop {
        let wraps = WRAPS.load(Ordering::Acquire);
        let current = SYST::get_current();
        if WRAPS.load(Ordering::Acquire) == wraps {
            return u64::from(wraps) * (u64::from(SYST_RELOAD) + 1) + u64::from(SYST_RELOAD - current);
        }
    }
}

/// Counts SysTick's wraps for [`now`].
#[exception]
fn SysTick() {
    WRAPS.fetch_add(1, Ordering::AcqRel);
}

/// Fills the free stack, from the end of the static RAM to just below the stack pointer, with
/// [`PAINT`].
fn paint_stack() {
    let bottom = core::ptr::addr_of!(__sheap) as usize;
    let limit = (cortex_m::register::msp::read() as usize).saturating_sub(PAINT_MARGIN);
    for address in (bottom..limit).step_by(4) {
        // SAFETY: the words between the end of the static RAM and the stack pointer (less a
        // margin for this function's frame) are free stack that nothing has used yet.
        unsafe { (address as *mut u32).write_volatile(PAINT) };
    }
}

/// Bytes of stack used so far: from the top of RAM down to the lowest word no longer painted.
fn stack_high_water() -> usize {
    let bottom = core::ptr::addr_of!(__sheap) as usize;
    let top = core::ptr::addr_of!(_stack_start) as usize;
    // SAFETY: every address between the end of the static RAM and the top of RAM is RAM.
    let untouched = (bottom..top)
        .step_by(4)
        .take_while(|address| unsafe { (*address as *const u32).read_volatile() } == PAINT)
        .count();
    top - bottom - 4 * untouched
}

/// Logs the panic over defmt and ends the run with a failure status.
#[panic_handler]
fn panic(info: &core::panic::PanicInfo) -> ! {
    defmt::error!("panic: {}", defmt::Display2Format(info));
    debug::exit(debug::EXIT_FAILURE);
    loop {
        cortex_m::asm::wfi();
    }
}
