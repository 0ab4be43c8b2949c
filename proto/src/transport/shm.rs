//! The small shared-memory objects of a domain (the tick's countdown word, the agents' gate):
//! one process creates each and owns it (it goes with that process), the others open it, and
//! an opened object is checked to be as large as its kind needs.

use super::{Domain, TransportError};
use iceoryx2::prelude::*;
use iceoryx2_bb_posix::access_mode::AccessMode;
use iceoryx2_bb_posix::creation_mode::CreationMode;
use iceoryx2_bb_posix::permission::Permission;
use iceoryx2_bb_posix::shared_memory::{SharedMemory, SharedMemoryBuilder};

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
pub(super) fn create(
    domain: &Domain,
    what: &str,
    size: usize,
) -> Result<SharedMemory, TransportError> {
    SharedMemoryBuilder::new(&name(domain, what)?)
        .creation_mode(CreationMode::PurgeAndCreate)
        .size(size)
        .permission(Permission::OWNER_READ_WRITE)
        .zero_memory(true)
        .create()
        .map_err(|e| error(what, format!("create: {e:?}")))
}

/// Opens the domain's object `what`, which must hold at least `size` bytes.
pub(super) fn open(
    domain: &Domain,
    what: &str,
    size: usize,
) -> Result<SharedMemory, TransportError> {
    let shm = SharedMemoryBuilder::new(&name(domain, what)?)
        .open_existing(AccessMode::ReadWrite)
        .map_err(|e| error(what, format!("open: {e:?}")))?;
    if shm.size() < size {
        return Err(error(what, format!("{} bytes, too small", shm.size())));
    }
    Ok(shm)
}
