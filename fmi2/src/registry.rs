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

use std::ffi::c_void;
use std::sync::atomic::{AtomicBool, AtomicPtr, AtomicU32, AtomicUsize, Ordering};

/// Live instances per FMU type and process.
pub const CAPACITY: usize = 1 << 14;
const INDEX_BITS: u32 = 20;
const ALIGN_BITS: u32 = 4;

struct Slot {
    ptr: AtomicPtr<c_void>,
    gen: AtomicU32,
    busy: AtomicBool,
}

impl Slot {
    const fn new() -> Self {
        Slot {
            ptr: AtomicPtr::new(std::ptr::null_mut()),
            gen: AtomicU32::new(0),
            busy: AtomicBool::new(false),
        }
    }
    fn try_take(&self) -> bool {
        self.busy
            .compare_exchange(false, true, Ordering::Acquire, Ordering::Relaxed)
            .is_ok()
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
}

impl Guard<'_> {
    pub fn ptr(&self) -> *mut c_void {
        self.ptr
    }
}

impl Drop for Guard<'_> {
    fn drop(&mut self) {
        self.slot.busy.store(false, Ordering::Release);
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
            if !slot.ptr.load(Ordering::Acquire).is_null() || !slot.try_take() {
                continue;
            }
            if !slot.ptr.load(Ordering::Acquire).is_null() {
                slot.busy.store(false, Ordering::Release);
                continue;
            }
            let mut gen = slot.gen.load(Ordering::Relaxed).wrapping_add(1);
            if gen == 0 {
                gen = 1;
            }
            slot.gen.store(gen, Ordering::Release);
            slot.ptr.store(ptr, Ordering::Release);
            slot.busy.store(false, Ordering::Release);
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
        if !slot.try_take() {
            return Err(Refusal::Busy);
        }
        // re-check under the flag: a free on another thread may have come in between
        let ptr = slot.ptr.load(Ordering::Acquire);
        if slot.gen.load(Ordering::Acquire) != gen || ptr.is_null() {
            slot.busy.store(false, Ordering::Release);
            return Err(Refusal::NotLive);
        }
        Ok(Guard { slot, ptr })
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
    fn a_slot_is_reused_with_a_new_generation() {
        static R: Registry = Registry::new();
        let mut seen = Vec::new();
        for _ in 0..3 * CAPACITY {
            let h = R.register(8 as *mut c_void).unwrap();
            assert!(!seen.contains(&h) || seen.len() > 8);
            if seen.len() < 8 {
                seen.push(h);
            }
            let g = R.acquire(h).unwrap();
            R.unregister(g);
        }
        for h in seen {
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
