//! Live instances of one FMU type. The `fmi2Component` a host receives is not the
//! instance's address but a handle: a slot index and a generation. A call with a value
//! that is not the handle of a live instance is refused without touching any memory
//! behind it, a second fmi2FreeInstance is a no-op, and a freed handle stays invalid
//! even when the allocator puts a new instance at the same address.
//!
//! Each slot also carries a busy flag, taken for the duration of every call: a call that
//! re-enters the same instance (from the host's logger) or races with another thread on
//! it is refused instead of aliasing the instance. Taking the flag is one atomic
//! compare-exchange that never waits, so the step path does not lock.
//!
//! An fmi2FreeInstance that meets a busy instance (called from the host's logger during
//! another call, or racing one on another thread) cannot free it and cannot touch it; it
//! marks the slot instead, and the call holding the instance logs, before it returns, that
//! the free was ignored (abi.rs): the holder releases the slot only by a compare-exchange
//! from BUSY, so a mark that comes in at any time before is seen. The instance stays live:
//! freeing it under the running call, or after the host's free returned, would use memory
//! the host may already have released. Registration and validation hold a slot only for a
//! few instructions, in a state of their own (PROBING) that the others wait out, so that
//! such a hold is never taken for a call that would report a refused free.

use std::ffi::c_void;
use std::sync::atomic::{AtomicPtr, AtomicU32, AtomicU8, AtomicUsize, Ordering};

const IDLE: u8 = 0;
/// Held by a call.
const BUSY: u8 = 1;
/// Held by a call, and an fmi2FreeInstance came in meanwhile.
const BUSY_FREE_REFUSED: u8 = 2;
/// Held for a moment by `register` or `acquire` while they check the slot.
const PROBING: u8 = 3;

/// Live instances per FMU type and process.
pub const CAPACITY: usize = 1 << 14;
const INDEX_BITS: u32 = 20;
const ALIGN_BITS: u32 = 4;

struct Slot {
    ptr: AtomicPtr<c_void>,
    gen: AtomicU32,
    busy: AtomicU8,
}

impl Slot {
    const fn new() -> Self {
        Slot {
            ptr: AtomicPtr::new(std::ptr::null_mut()),
            gen: AtomicU32::new(0),
            busy: AtomicU8::new(IDLE),
        }
    }
    /// IDLE -> PROBING; waits out another probe (a few instructions), fails on a call.
    fn try_probe(&self) -> bool {
        loop {
            match self
                .busy
                .compare_exchange(IDLE, PROBING, Ordering::Acquire, Ordering::Relaxed)
            {
                Ok(_) => return true,
                Err(PROBING) => std::hint::spin_loop(),
                Err(_) => return false,
            }
        }
    }
    fn release(&self) {
        self.busy.store(IDLE, Ordering::Release);
    }
}

pub struct Registry {
    slots: [Slot; CAPACITY],
    cursor: AtomicUsize,
}

/// Why a handle was refused.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Refusal {
    /// NULL, never issued, or freed.
    NotLive,
    /// In use by another call on this instance (re-entrant, or from another thread).
    Busy,
}

/// Exclusive use of one live instance until dropped.
pub struct Guard<'a> {
    slot: &'a Slot,
    ptr: *mut c_void,
    released: bool,
}

impl Guard<'_> {
    pub fn ptr(&self) -> *mut c_void {
        self.ptr
    }

    /// End the call: true when the slot is released. False when an fmi2FreeInstance was
    /// refused meanwhile: the guard still holds the instance (the mark is taken back), the
    /// caller says so and calls again.
    pub fn try_release(&mut self) -> bool {
        match self
            .slot
            .busy
            .compare_exchange(BUSY, IDLE, Ordering::AcqRel, Ordering::Relaxed)
        {
            Ok(_) => {
                self.released = true;
                true
            }
            Err(_) => {
                // only this guard's call can have set anything but BUSY_FREE_REFUSED here
                self.slot.busy.store(BUSY, Ordering::Release);
                false
            }
        }
    }
}

impl Drop for Guard<'_> {
    fn drop(&mut self) {
        if !self.released {
            self.slot.release();
        }
    }
}

fn encode(index: usize, gen: u32) -> *mut c_void {
    ((((gen as u64) << INDEX_BITS) | (index as u64 + 1)) << ALIGN_BITS) as usize as *mut c_void
}

fn decode(h: *mut c_void) -> Option<(usize, u32)> {
    let v = h as usize as u64;
    if v & ((1 << ALIGN_BITS) - 1) != 0 {
        return None;
    }
    let v = v >> ALIGN_BITS;
    let index = (v & ((1 << INDEX_BITS) - 1)).checked_sub(1)? as usize;
    let gen = u32::try_from(v >> INDEX_BITS).ok()?;
    (index < CAPACITY && gen != 0).then_some((index, gen))
}

impl Registry {
    #[allow(clippy::new_without_default)] // a `static` needs a const constructor
    pub const fn new() -> Self {
        Registry {
            slots: [const { Slot::new() }; CAPACITY],
            cursor: AtomicUsize::new(0),
        }
    }

    /// Record a new live instance; None when every slot is taken.
    pub fn register(&self, ptr: *mut c_void) -> Option<*mut c_void> {
        let start = self.cursor.load(Ordering::Relaxed);
        for i in 0..CAPACITY {
            let index = (start + i) % CAPACITY;
            let slot = &self.slots[index];
            if !slot.ptr.load(Ordering::Acquire).is_null() || !slot.try_probe() {
                continue;
            }
            if !slot.ptr.load(Ordering::Acquire).is_null() {
                slot.release();
                continue;
            }
            let mut gen = slot.gen.load(Ordering::Relaxed).wrapping_add(1);
            if gen == 0 {
                gen = 1;
            }
            slot.gen.store(gen, Ordering::Release);
            slot.ptr.store(ptr, Ordering::Release);
            slot.release();
            self.cursor.store(index + 1, Ordering::Relaxed);
            return Some(encode(index, gen));
        }
        None
    }

    /// Exclusive use of the instance behind `handle`, if it is live and not in use.
    pub fn acquire(&self, handle: *mut c_void) -> Result<Guard<'_>, Refusal> {
        let (index, gen) = decode(handle).ok_or(Refusal::NotLive)?;
        let slot = &self.slots[index];
        if slot.gen.load(Ordering::Acquire) != gen || slot.ptr.load(Ordering::Acquire).is_null() {
            return Err(Refusal::NotLive);
        }
        if !slot.try_probe() {
            return Err(Refusal::Busy);
        }
        // re-check under the flag: a free on another thread may have come in between
        let ptr = slot.ptr.load(Ordering::Acquire);
        if slot.gen.load(Ordering::Acquire) != gen || ptr.is_null() {
            slot.release();
            return Err(Refusal::NotLive);
        }
        slot.busy.store(BUSY, Ordering::Release);
        Ok(Guard {
            slot,
            ptr,
            released: false,
        })
    }

    /// For fmi2FreeInstance: exclusive use as `acquire`; when the instance is busy, the
    /// holder is told (`Guard::try_release` fails once) and Busy is returned.
    pub fn acquire_for_free(&self, handle: *mut c_void) -> Result<Guard<'_>, Refusal> {
        loop {
            match self.acquire(handle) {
                Err(Refusal::Busy) => {}
                other => return other,
            }
            let (index, gen) = decode(handle).ok_or(Refusal::NotLive)?;
            let slot = &self.slots[index];
            // the instance may have been freed and its slot reused since: not ours to mark
            if slot.gen.load(Ordering::Acquire) != gen || slot.ptr.load(Ordering::Acquire).is_null()
            {
                return Err(Refusal::NotLive);
            }
            match slot.busy.compare_exchange(
                BUSY,
                BUSY_FREE_REFUSED,
                Ordering::AcqRel,
                Ordering::Relaxed,
            ) {
                Ok(_) | Err(BUSY_FREE_REFUSED) => return Err(Refusal::Busy),
                Err(PROBING) => std::hint::spin_loop(),
                Err(_) => {} // released meanwhile: try to take it again
            }
        }
    }

    /// End the instance's life: its handle becomes invalid; returns the pointer to free.
    pub fn unregister(&self, guard: Guard<'_>) -> *mut c_void {
        let slot = guard.slot;
        let ptr = slot.ptr.swap(std::ptr::null_mut(), Ordering::AcqRel);
        drop(guard);
        ptr
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn handles_are_checked_by_value() {
        static R: Registry = Registry::new();
        let a = Box::into_raw(Box::new(1u64)) as *mut c_void;
        let h = R.register(a).unwrap();
        assert_eq!(R.acquire(h).unwrap().ptr(), a);
        // busy while held: a nested acquire is refused
        let g = R.acquire(h).unwrap();
        assert_eq!(R.acquire(h).err(), Some(Refusal::Busy));
        let p = R.unregister(g);
        assert_eq!(p, a);
        drop(unsafe { Box::from_raw(p as *mut u64) });
        // freed: refused, and a new instance at any address gets a different handle
        assert_eq!(R.acquire(h).err(), Some(Refusal::NotLive));
        let b = Box::into_raw(Box::new(2u64)) as *mut c_void;
        let h2 = R.register(b).unwrap();
        assert_ne!(h, h2);
        assert_eq!(R.acquire(h).err(), Some(Refusal::NotLive));
        for junk in [0usize, 1, 8, 0xdead_beef, usize::MAX, 16] {
            assert_eq!(R.acquire(junk as *mut c_void).err(), Some(Refusal::NotLive));
        }
        let g = R.acquire(h2).unwrap();
        drop(unsafe { Box::from_raw(R.unregister(g) as *mut u64) });
    }

    #[test]
    fn a_free_during_a_call_is_refused_and_reported_to_the_holder() {
        static R: Registry = Registry::new();
        let a = Box::into_raw(Box::new(1u64)) as *mut c_void;
        let h = R.register(a).unwrap();
        let mut g = R.acquire(h).unwrap();
        assert_eq!(R.acquire_for_free(h).err(), Some(Refusal::Busy));
        assert_eq!(R.acquire_for_free(h).err(), Some(Refusal::Busy));
        // other calls are still refused as busy while the report is pending
        assert_eq!(R.acquire(h).err(), Some(Refusal::Busy));
        // the holder cannot release without seeing the mark; then it can
        assert!(!g.try_release());
        assert_eq!(R.acquire(h).err(), Some(Refusal::Busy));
        assert!(g.try_release());
        drop(g);
        // the instance stayed live: a later free works
        let g = R.acquire_for_free(h).unwrap();
        drop(unsafe { Box::from_raw(R.unregister(g) as *mut u64) });
        assert_eq!(R.acquire_for_free(h).err(), Some(Refusal::NotLive));
    }

    #[test]
    fn frees_racing_calls_on_threads_are_each_refused_or_done_never_lost() {
        static R: Registry = Registry::new();
        for _ in 0..200 {
            let h = R.register(16 as *mut c_void).unwrap() as usize;
            let (reports, freed) = std::thread::scope(|s| {
                let caller = s.spawn(|| {
                    let mut reports = 0;
                    for _ in 0..200 {
                        let Ok(mut g) = R.acquire(h as *mut c_void) else {
                            continue;
                        };
                        while !g.try_release() {
                            reports += 1;
                        }
                    }
                    reports
                });
                let freer = s.spawn(|| {
                    let mut refused = 0;
                    loop {
                        match R.acquire_for_free(h as *mut c_void) {
                            Ok(g) => {
                                R.unregister(g);
                                return (refused, true);
                            }
                            Err(Refusal::Busy) => refused += 1,
                            Err(Refusal::NotLive) => return (refused, false),
                        }
                    }
                });
                (caller.join().unwrap(), freer.join().unwrap())
            });
            // every refused free was reported by the call that held the instance, and the
            // free that found it idle freed it
            assert!(freed.1, "the free never got the instance");
            assert!(
                reports <= freed.0,
                "{reports} reports of {} refused frees",
                freed.0
            );
            assert_eq!(reports == 0, freed.0 == 0, "a refused free went unreported");
        }
    }

    #[test]
    fn a_slot_is_reused_with_a_new_generation() {
        static R: Registry = Registry::new();
        // every slot is used three times over: no handle is ever issued twice
        let mut seen = std::collections::HashSet::new();
        for _ in 0..3 * CAPACITY {
            let h = R.register(8 as *mut c_void).unwrap();
            assert!(seen.insert(h as usize), "handle {h:?} issued twice");
            let g = R.acquire(h).unwrap();
            R.unregister(g);
        }
        for h in seen.into_iter().take(64) {
            let h = h as *mut c_void;
            assert_eq!(R.acquire(h).err(), Some(Refusal::NotLive));
        }
    }

    #[test]
    fn a_freed_handle_stays_refused_while_its_slot_lives_again() {
        static R: Registry = Registry::new();
        let old = R.register(8 as *mut c_void).unwrap();
        R.unregister(R.acquire(old).unwrap());
        // go once round the slots, so that the next instance takes the old one's slot
        let mut new = old;
        for _ in 0..CAPACITY {
            new = R.register(16 as *mut c_void).unwrap();
            if decode(new).unwrap().0 == decode(old).unwrap().0 {
                break;
            }
            R.unregister(R.acquire(new).unwrap());
        }
        assert_eq!(decode(new).unwrap().0, decode(old).unwrap().0);
        assert_ne!(new, old);
        assert_eq!(R.acquire(old).err(), Some(Refusal::NotLive));
        assert_eq!(R.acquire(new).unwrap().ptr(), 16 as *mut c_void);
    }
}
