//! Cancelling a running batch from another thread (Ctrl-C in Python): a per-thread flag that
//! the backends' loops ([`crate::backend`]'s CPU chunks, [`crate::gpu`]'s dispatches) check at
//! each work unit. A leaf module, so that neither of them imports the other for it.

use crate::error::Result;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

thread_local! {
    /// The cancel flag of the batch running on this thread ([`with_cancel`]).
    static CANCEL: std::cell::RefCell<Option<Arc<AtomicBool>>> = const { std::cell::RefCell::new(None) };
}

/// Runs `f` on this thread with `flag` as its cancel flag: once another thread sets it, every
/// backend run inside `f` stops at its next work unit (a CPU chunk of
/// [`crate::backend`], a GPU dispatch) with [`Error::Cancelled`](crate::error::Error).
/// The backends' loops run on the calling thread (rayon and the device do the work inside a
/// unit), so the flag is per thread: two batches on two threads are cancelled apart. The
/// Python package sets it from `KeyboardInterrupt`.
pub fn with_cancel<T>(flag: &Arc<AtomicBool>, f: impl FnOnce() -> T) -> T {
    struct Restore(Option<Arc<AtomicBool>>);
    impl Drop for Restore {
        fn drop(&mut self) {
            let old = self.0.take();
            CANCEL.with(|c| *c.borrow_mut() = old);
        }
    }
    let _restore = Restore(CANCEL.with(|c| c.borrow_mut().replace(flag.clone())));
    f()
}

/// `Err(Cancelled)` when this thread's batch has been cancelled ([`with_cancel`]).
pub fn check_cancel() -> Result<()> {
    let cancelled = CANCEL.with(|c| {
        c.borrow()
            .as_ref()
            .is_some_and(|f| f.load(Ordering::Relaxed))
    });
    if cancelled {
        Err(crate::error::Error::Cancelled)
    } else {
        Ok(())
    }
}
