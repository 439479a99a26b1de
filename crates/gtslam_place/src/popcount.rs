//! Runtime dispatch to the CPU's `popcnt` instruction for Hamming-distance loops.
//!
//! The wheel targets baseline x86-64, where `u64::count_ones` compiles to a dozen bit-twiddling
//! instructions. [`with_popcnt`] runs a closure inside a function compiled with the `popcnt`
//! target feature when the CPU has it (every x86-64 CPU since 2008), so the inlined
//! [`crate::Descriptor::distance`] calls in the closure become four `popcnt` instructions.

/// Runs `f`, compiled with hardware popcount where the CPU supports it.
#[inline]
pub(crate) fn with_popcnt<R>(f: impl FnOnce() -> R) -> R {
    #[cfg(target_arch = "x86_64")]
    {
        if std::arch::is_x86_feature_detected!("popcnt") {
            #[allow(unsafe_code)]
            // SAFETY: the CPU supports `popcnt`, the only feature `call_popcnt` enables.
            return unsafe { call_popcnt(f) };
        }
    }
    f()
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "popcnt")]
fn call_popcnt<R>(f: impl FnOnce() -> R) -> R {
    f()
}
