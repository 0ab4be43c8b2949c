//! The small shared-memory objects of a domain (the tick's countdown word, the agents' gate):
//! one process creates each and owns it (it goes with that process), the others open it, and
//! an opened object is checked to be as large as its kind needs. [`Shared`] is the one place
//! that views such a mapping as a typed value.

use super::{Domain, TransportError};
use iceoryx2::prelude::*;
use iceoryx2_bb_posix::access_mode::AccessMode;
use iceoryx2_bb_posix::creation_mode::CreationMode;
use iceoryx2_bb_posix::permission::Permission;
use iceoryx2_bb_posix::shared_memory::{SharedMemory, SharedMemoryBuilder};
use std::marker::PhantomData;
use std::ptr::NonNull;
use std::sync::atomic::AtomicU64;

/// A value that may live in a mapping shared by several processes at once: valid when every
/// byte is zero, and touched only through atomics.
///
/// # Safety
///
/// An implementor is an atomic, or a `#[repr(C)]` struct of atomics only; all-zero bytes are
/// a valid value of it, and its alignment is at most a page.
pub(super) unsafe trait SharedWords: Sync {}

// SAFETY: an atomic integer; zero is a valid value.
unsafe impl SharedWords for AtomicU64 {}

/// A domain's shared object of type `T`, mapped into this process.
pub(super) struct Shared<T: SharedWords> {
    /// The mapping, kept (and unmapped on drop) for as long as the view below is used.
    _mapping: SharedMemory,
    at: NonNull<T>,
    _kind: PhantomData<T>,
}

// SAFETY: `T` is `Sync` and touched only through atomics; the mapping is not thread-bound.
unsafe impl<T: SharedWords> Send for Shared<T> {}
// SAFETY: as above.
unsafe impl<T: SharedWords> Sync for Shared<T> {}

impl<T: SharedWords> Shared<T> {
    /// Creates the domain's object `what`, zeroed ([`create`]).
    pub(super) fn create(domain: &Domain, what: &str) -> Result<Shared<T>, TransportError> {
        Ok(Shared::of(create(domain, what, std::mem::size_of::<T>())?))
    }

    /// Opens the domain's object `what`, checked to be large enough ([`open`]).
    pub(super) fn open(domain: &Domain, what: &str) -> Result<Shared<T>, TransportError> {
        Ok(Shared::of(open(domain, what, std::mem::size_of::<T>())?))
    }

    fn of(shm: SharedMemory) -> Shared<T> {
        let at = shm.base_address().cast::<T>();
        Shared {
            _mapping: shm,
            at,
            _kind: PhantomData,
        }
    }

    /// The shared value.
    pub(super) fn get(&self) -> &T {
        // SAFETY: the mapping is page-aligned, at least `size_of::<T>()` bytes long (checked
        // when opened, sized when created), zeroed when created (a valid `T`), and lives as
        // long as `self._mapping`; every process touches it only through atomics (`SharedWords`).
        unsafe { self.at.as_ref() }
    }
}

fn error(what: &str, detail: String) -> TransportError {
    TransportError::Service {
        service: what.to_string(),
        detail,
    }
}

fn name(domain: &Domain, what: &str) -> Result<FileName, TransportError> {
    let name = format!("{}{what}", domain.prefix());
    FileName::new(name.as_bytes()).map_err(|e| error(what, format!("bad name {name}: {e:?}")))
}

/// Creates the domain's object `what` of `size` zeroed bytes, replacing one a dead run left.
fn create(domain: &Domain, what: &str, size: usize) -> Result<SharedMemory, TransportError> {
    SharedMemoryBuilder::new(&name(domain, what)?)
        .creation_mode(CreationMode::PurgeAndCreate)
        .size(size)
        .permission(Permission::OWNER_READ_WRITE)
        .zero_memory(true)
        .create()
        .map_err(|e| error(what, format!("create: {e:?}")))
}

/// Opens the domain's object `what`, which must hold at least `size` bytes.
fn open(domain: &Domain, what: &str, size: usize) -> Result<SharedMemory, TransportError> {
    let shm = SharedMemoryBuilder::new(&name(domain, what)?)
        .open_existing(AccessMode::ReadWrite)
        .map_err(|e| error(what, format!("open: {e:?}")))?;
    if shm.size() < size {
        return Err(error(what, format!("{} bytes, too small", shm.size())));
    }
    Ok(shm)
}
