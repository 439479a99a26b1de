//! Runtime dispatch to the CPU's `popcnt` instruction for Hamming-distance loops.
//!
//! The wheel targets baseline x86-64, where `u64::count_ones` compiles to a dozen bit-twiddling
//! instructions. [`popcnt_kernel!`] defines a function whose body is compiled twice: once with
//! the `popcnt` target feature, taken when the CPU has it (every x86-64 CPU since 2008), and
//! once portably. The body and the distance helpers it calls must be `#[inline(always)]` so
//! that they are compiled inside the feature-enabled copy.

/// Defines `fn $name(args) -> ret { body }` with the body compiled for hardware popcount
/// where the CPU supports it (with `gtslam_geometry`'s AVX2 resampling and the database's
/// prefetch hint, the only `unsafe` in the core crates: calling a function compiled for a CPU
/// feature the CPU was checked to have).
macro_rules! popcnt_kernel {
    ($(#[$meta:meta])* fn $name:ident($($arg:ident: $ty:ty),* $(,)?) -> $ret:ty $body:block) => {
        $(#[$meta])*
        fn $name($($arg: $ty),*) -> $ret {
            #[allow(clippy::inline_always)] // the body must be compiled inside `fast`
            #[inline(always)]
            fn body($($arg: $ty),*) -> $ret $body

            #[cfg(target_arch = "x86_64")]
            {
                #[target_feature(enable = "popcnt")]
                fn fast($($arg: $ty),*) -> $ret {
                    body($($arg),*)
                }
                if std::arch::is_x86_feature_detected!("popcnt") {
                    #[allow(unsafe_code)]
                    // SAFETY: the CPU supports `popcnt`, the only feature `fast` enables.
                    return unsafe { fast($($arg),*) };
                }
            }
            body($($arg),*)
        }
    };
}

pub(crate) use popcnt_kernel;
