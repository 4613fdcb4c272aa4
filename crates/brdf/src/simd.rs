//! The one runtime dispatch of the models' f32 kernels between instruction sets.
//!
//! A model picks an [`Isa`] once per request (at `prepare`, from [`Isa::best`]) and runs each
//! batch through [`dispatch`], which calls the kernel from a function compiled with that
//! instruction set enabled. The kernels are `#[inline(always)]` generic code, so the call
//! inlines them there and the whole loop is compiled for the wider vectors; the choice is
//! made once per batch, never per element.
//!
//! The AVX2 build enables AVX2 only (no FMA), so LLVM never contracts a multiply and an add:
//! every build performs the same operations in the same order and gives the same bits, only
//! the vector width differs ([`for_each_isa`] lets tests check that).
//!
//! Why not the `multiversion` crate: its attribute wraps one function, but these kernels are
//! generic over marker types and const generics and are selected per request, and the tests
//! must call each build explicitly to compare them; a function that takes the kernel as a
//! closure does all of that in a few lines.

/// An instruction set the f32 kernels are built for. A value other than [`Isa::BASELINE`] can
/// only be obtained on a CPU that has it, so [`dispatch`] is safe.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) struct Isa(Level);

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Level {
    /// The build's target (SSE2 on x86-64).
    Baseline,
    /// AVX2 (8 f32 lanes), detected at run time.
    #[cfg(target_arch = "x86_64")]
    Avx2,
}

impl Isa {
    pub(crate) const BASELINE: Isa = Isa(Level::Baseline);

    /// AVX2 when this CPU has it (runtime detection, cached by std).
    pub(crate) fn avx2() -> Option<Isa> {
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("avx2") {
            return Some(Isa(Level::Avx2));
        }
        None
    }

    /// The widest instruction set this CPU runs.
    pub(crate) fn best() -> Isa {
        Isa::avx2().unwrap_or(Isa::BASELINE)
    }

    #[cfg(test)]
    pub(crate) fn name(self) -> &'static str {
        match self.0 {
            Level::Baseline => "baseline",
            #[cfg(target_arch = "x86_64")]
            Level::Avx2 => "avx2",
        }
    }
}

/// Runs `kernel` compiled for `isa`.
#[inline(always)]
pub(crate) fn dispatch<R>(isa: Isa, kernel: impl FnOnce() -> R) -> R {
    match isa.0 {
        Level::Baseline => kernel(),
        #[cfg(target_arch = "x86_64")]
        // SAFETY: an `Isa` holding `Avx2` is only made by `Isa::avx2`, after the CPU reported
        // AVX2, so it executes every instruction of `run_avx2`.
        Level::Avx2 => unsafe { run_avx2(kernel) },
    }
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn run_avx2<R>(kernel: impl FnOnce() -> R) -> R {
    kernel()
}

/// For tests: calls `f` with the baseline build and then with every other build this CPU
/// runs, and says on stderr which builds could not run here (so a pass on a machine without
/// AVX2 does not claim to have compared it).
#[cfg(test)]
pub(crate) fn for_each_isa(test: &str, mut f: impl FnMut(Isa)) {
    f(Isa::BASELINE);
    match Isa::avx2() {
        Some(isa) => f(isa),
        None => eprintln!("{test}: no AVX2 on this CPU, only the baseline build was tested"),
    }
}
