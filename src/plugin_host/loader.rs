//! Loads one plugin file: dlopen (leaked, never closed: unloading a library whose threads, TLS destructors or atexit handlers are still live crashes the process later), the entry symbol,
//! the ABI version gate, and a checked copy of the descriptor.

use super::isolation::{IsolatedPlugin, Isolation};
use augur_plugin::abi::*;
use std::fmt;
use std::path::{Path, PathBuf};
use std::sync::Arc;

/// Why a file could not be loaded as a plugin. The message always names the file.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum LoadError {
    #[error("{}: no such file", path.display())]
    NotFound { path: PathBuf },
    #[error("{}: not a loadable shared library ({reason})", path.display())]
    NotASharedLibrary { path: PathBuf, reason: String },
    #[error("{}: not an augur plugin: it does not export the entry symbol `{}`", path.display(), AUGUR_ENTRY_SYMBOL)]
    MissingEntry { path: PathBuf },
    #[error("{}: `{}` returned no descriptor (the plugin failed to initialise)", path.display(), AUGUR_ENTRY_SYMBOL)]
    EntryFailed { path: PathBuf },
    #[error(
        "{}: plugin ABI {}.{} is incompatible with this augur's plugin ABI {}.{} (major versions differ); \
         rebuild the plugin against augur-plugin {}.x",
        path.display(), plugin.0, plugin.1, host.0, host.1, host.0
    )]
    AbiMajorMismatch { path: PathBuf, plugin: (u16, u16), host: (u16, u16) },
    #[error("{}: malformed plugin descriptor: {reason}", path.display())]
    Malformed { path: PathBuf, reason: String },
    /// Reported by the child process that loads an isolated plugin (the message names the file).
    #[error("{message}")]
    InChild { path: PathBuf, message: String },
}

/// A loaded plugin file and what it offers.
#[derive(Debug)]
pub struct PluginLibrary {
    pub path: PathBuf,
    pub name: String,
    pub version: String,
    pub abi: (u16, u16),
    pub envs: Vec<EnvFactory>,
    pub models: Vec<ModelFactory>,
}

/// A factory of a loaded plugin: `T` is its ABI table entry ([`AugurEnvFactory`] or
/// [`AugurModelFactory`]).
#[derive(Clone)]
pub struct Factory<T> {
    pub id: String,
    pub version: String,
    pub description: String,
    pub path: Arc<PathBuf>,
    /// Env factories only (ABI 1.1): the scripted demonstrator the env offers for collection.
    pub demonstrator: Option<augur_plugin::DemonstratorOffer>,
    pub(crate) handle: FactoryHandle<T>,
}

/// An env factory of a loaded plugin.
pub type EnvFactory = Factory<AugurEnvFactory>;
/// A model factory of a loaded plugin.
pub type ModelFactory = Factory<AugurModelFactory>;

impl<T> fmt::Debug for Factory<T> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("Factory")
            .field("id", &self.id)
            .field("version", &self.version)
            .field("path", &self.path)
            .field("handle", &self.handle)
            .finish()
    }
}

impl<T> Factory<T> {
    /// Where this factory's instances run.
    pub fn isolation(&self) -> Isolation {
        match &self.handle {
            FactoryHandle::Local(_) => Isolation::None,
            FactoryHandle::Isolated(p) => p.mode,
        }
    }
}

/// What the loader reads from an ABI factory table entry; env and model entries share their
/// 1.0 layout up to `create`, whose type differs.
pub(crate) trait AbiFactory: Sized + 'static {
    /// "env" or "model", for messages.
    const KIND: &'static str;
    /// Where `create` sits, to check it for null before any reference to the entry exists.
    const CREATE_OFFSET: usize;
    /// The entry's leading `struct_size`.
    ///
    /// # Safety
    /// `entry` is non-null and points to at least that leading u32.
    unsafe fn struct_size(entry: *const Self) -> u32;
    /// `(id, version, description)`, read field by field: an entry of an older minor is shorter
    /// than `Self`, so no reference to a whole `Self` is made.
    ///
    /// # Safety
    /// `entry` is a table entry of at least the 1.0 size.
    unsafe fn strings(entry: *const Self) -> [AugurStr; 3];
    /// The entry's demonstrator offer (env entries of ABI 1.1 only), checked.
    ///
    /// # Safety
    /// `entry` is a table entry of at least the 1.0 size in a never-unloaded plugin.
    unsafe fn demonstrator(
        path: &Path,
        id: &str,
        entry: *const Self,
    ) -> Result<Option<augur_plugin::DemonstratorOffer>, LoadError> {
        let _ = (path, id, entry);
        Ok(None)
    }
}

impl AbiFactory for AugurEnvFactory {
    const KIND: &'static str = "env";
    const CREATE_OFFSET: usize = core::mem::offset_of!(AugurEnvFactory, create);
    unsafe fn struct_size(entry: *const Self) -> u32 {
        // SAFETY: the caller guarantees the leading field is readable; only it is read.
        unsafe { core::ptr::addr_of!((*entry).struct_size).read() }
    }
    unsafe fn strings(entry: *const Self) -> [AugurStr; 3] {
        // SAFETY: the three fields lie inside the 1.0 layout, which the caller guarantees is readable.
        unsafe {
            [
                core::ptr::addr_of!((*entry).id).read(),
                core::ptr::addr_of!((*entry).version).read(),
                core::ptr::addr_of!((*entry).description).read(),
            ]
        }
    }
    unsafe fn demonstrator(
        path: &Path,
        id: &str,
        entry: *const Self,
    ) -> Result<Option<augur_plugin::DemonstratorOffer>, LoadError> {
        // SAFETY: forwarded contract: `entry` is a checked table entry of a never-unloaded plugin.
        let Some(d) = (unsafe { demonstrator_factory(entry) }) else { return Ok(None) };
        let bad = |reason: String| LoadError::Malformed {
            path: path.into(),
            reason: format!("env factory '{id}': its demonstrator {reason}"),
        };
        // SAFETY: `d` is non-null and points to the plugin's static demonstrator entry, whose leading u32 is its size.
        let size = unsafe { core::ptr::addr_of!((*d).struct_size).read() } as usize;
        if size < core::mem::size_of::<AugurDemonstratorFactory>() {
            return Err(bad(format!("factory struct_size {size} is below the ABI 1.1 size")));
        }
        // SAFETY: the entry covers the 1.1 layout (checked above), so the word at `create` is readable.
        if unsafe { null_fn_at(d.cast(), core::mem::offset_of!(AugurDemonstratorFactory, create)) } {
            return Err(bad("has a null `create` function pointer".into()));
        }
        // SAFETY: the entry covers the 1.1 layout and its `create` is non-null (checked), so a reference is valid.
        let offer_text = read_str(path, &format!("env factory '{id}' demonstrator offer"), unsafe { (*d).offer })?;
        let offer: augur_plugin::DemonstratorOffer =
            serde_json::from_str(&offer_text).map_err(|e| bad(format!("offer is not valid JSON: {e}")))?;
        offer.check().map_err(|e| bad(format!("offer: {e}")))?;
        Ok(Some(offer))
    }
}

/// The demonstrator entry an env factory entry points to, when its `struct_size` covers the
/// ABI 1.1 field and the pointer is non-null.
///
/// # Safety
/// `entry` is a table entry of at least the 1.0 size in a never-unloaded plugin.
pub(crate) unsafe fn demonstrator_factory(entry: *const AugurEnvFactory) -> Option<*const AugurDemonstratorFactory> {
    // SAFETY: the caller guarantees the leading u32 is readable.
    let size = unsafe { core::ptr::addr_of!((*entry).struct_size).read() } as usize;
    let end = core::mem::offset_of!(AugurEnvFactory, demonstrator) + core::mem::size_of::<*const ()>();
    if size < end {
        return None;
    }
    // SAFETY: `struct_size` covers the field (checked above); it is read as a raw pointer, which any bits are.
    let d = unsafe { core::ptr::addr_of!((*entry).demonstrator).read_unaligned() };
    (!d.is_null()).then_some(d)
}

impl AbiFactory for AugurModelFactory {
    const KIND: &'static str = "model";
    const CREATE_OFFSET: usize = core::mem::offset_of!(AugurModelFactory, create);
    unsafe fn struct_size(entry: *const Self) -> u32 {
        // SAFETY: the caller guarantees the leading field is readable; only it is read.
        unsafe { core::ptr::addr_of!((*entry).struct_size).read() }
    }
    unsafe fn strings(entry: *const Self) -> [AugurStr; 3] {
        // SAFETY: the three fields lie inside the 1.0 layout, which the caller guarantees is readable.
        unsafe {
            [
                core::ptr::addr_of!((*entry).id).read(),
                core::ptr::addr_of!((*entry).version).read(),
                core::ptr::addr_of!((*entry).description).read(),
            ]
        }
    }
}

/// Where a factory's instances are made: in this process, or in an isolated plugin process.
#[derive(Clone)]
pub(crate) enum FactoryHandle<T> {
    Local(FactoryPtr<T>),
    Isolated(Arc<IsolatedPlugin>),
}

impl<T> fmt::Debug for FactoryHandle<T> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Local(p) => p.fmt(f),
            Self::Isolated(p) => p.fmt(f),
        }
    }
}

/// A pointer into a plugin's `'static` factory table (an entry of at least the 1.0 size; an older
/// minor's entry is shorter than `T`, so its fields are read one by one, never through a `&T`).
#[derive(Clone, Copy)]
pub(crate) struct FactoryPtr<T>(pub(crate) *const T);

impl<T> fmt::Debug for FactoryPtr<T> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "FactoryPtr({:p})", self.0)
    }
}

// SAFETY: plugins are never unloaded and factory tables are immutable, so the pointer stays valid and means
// the same on any thread.
unsafe impl<T> Send for FactoryPtr<T> {}
// SAFETY: shared use only reads the immutable table and calls `create`, which the ABI marks [thread-safe].
unsafe impl<T> Sync for FactoryPtr<T> {}

/// The size of the v1.0 descriptor: plugins of any 1.x minor have at least these fields.
const DESCRIPTOR_V1_0_SIZE: usize =
    core::mem::offset_of!(AugurPluginDescriptor, model_factory_count) + core::mem::size_of::<usize>();
const MODEL_FACTORY_V1_0_SIZE: usize = core::mem::size_of::<AugurModelFactory>();

fn read_str(path: &Path, what: &str, s: AugurStr) -> Result<String, LoadError> {
    if s.ptr.is_null() && s.len > 0 {
        return Err(LoadError::Malformed {
            path: path.into(),
            reason: format!("{what} is a null pointer with length {}", s.len),
        });
    }
    // SAFETY: every caller passes a string of the descriptor or a factory: `len` readable bytes of 'static data
    // in a never-unloaded plugin (null only when empty, checked above); UTF-8 is checked here, not assumed.
    String::from_utf8(unsafe { s.as_bytes() }.to_vec())
        .map_err(|_| LoadError::Malformed { path: path.into(), reason: format!("{what} is not UTF-8") })
}

/// Reads `count` factories laid out `stride` bytes apart (newer minors append fields, so the
/// plugin's `struct_size` is the stride), checking each.
unsafe fn factory_table<T>(
    path: &Path,
    kind: &str,
    base: *const T,
    count: usize,
    min_size: usize,
    size_of: impl Fn(*const T) -> u32,
) -> Result<Vec<*const T>, LoadError> {
    if count == 0 {
        return Ok(vec![]);
    }
    if base.is_null() {
        return Err(LoadError::Malformed {
            path: path.into(),
            reason: format!("{count} {kind} factories but a null table"),
        });
    }
    if count > 10_000 {
        return Err(LoadError::Malformed {
            path: path.into(),
            reason: format!("implausible {kind} factory count {count}"),
        });
    }
    if !base.is_aligned() {
        return Err(LoadError::Malformed {
            path: path.into(),
            reason: format!("{kind} factory table at {base:p} is not aligned to {} bytes", std::mem::align_of::<T>()),
        });
    }
    let stride = size_of(base) as usize;
    // Every entry after the first starts `stride` bytes on, so a stride that is not a multiple of the
    // alignment would make the host read misaligned entries.
    if !stride.is_multiple_of(std::mem::align_of::<T>()) {
        return Err(LoadError::Malformed {
            path: path.into(),
            reason: format!(
                "{kind} factory struct_size {stride} is not a multiple of the entry's alignment ({} bytes)",
                std::mem::align_of::<T>()
            ),
        });
    }
    if stride < min_size {
        return Err(LoadError::Malformed {
            path: path.into(),
            reason: format!("{kind} factory struct_size {stride} is below the ABI 1.0 size {min_size}"),
        });
    }
    // SAFETY: i < count, so each offset stays inside the plugin's table of `count` entries `stride` bytes apart.
    Ok((0..count).map(|i| unsafe { (base as *const u8).add(i * stride) } as *const T).collect())
}

/// The factories of one table of a plugin that stays loaded: each entry's `create` checked for
/// null (by its raw word), its strings read as UTF-8.
///
/// # Safety
/// `base` and `count` come from a checked 1.x descriptor of a never-unloaded plugin.
unsafe fn local_factories<T: AbiFactory>(
    path: &Path,
    shared_path: &Arc<PathBuf>,
    base: *const T,
    count: usize,
    min_size: usize,
) -> Result<Vec<Factory<T>>, LoadError> {
    let kind = T::KIND;
    // SAFETY: as for this function; `factory_table` rejects a null table, implausible counts and entries
    // smaller than the 1.0 struct, and passes the closure non-null entry pointers.
    let entries = unsafe { factory_table(path, kind, base, count, min_size, |f| T::struct_size(f))? };
    let mut out = Vec::with_capacity(entries.len());
    for raw in entries {
        // SAFETY: `raw` is a table entry of at least the 1.0 size (checked in `factory_table`), so the word at
        // `create`'s offset is readable.
        if unsafe { null_fn_at(raw.cast(), T::CREATE_OFFSET) } {
            return Err(null_create(path, kind, raw.cast()));
        }
        // SAFETY: `raw` points to a 'static entry of at least the 1.0 size (checked in `factory_table`).
        let [id, version, description] = unsafe { T::strings(raw) };
        let id = read_str(path, &format!("{kind} factory id"), id)?;
        // SAFETY: `raw` is a checked entry of a never-unloaded plugin (this function's contract).
        let demonstrator = unsafe { T::demonstrator(path, &id, raw)? };
        out.push(Factory {
            id,
            demonstrator,
            version: read_str(path, &format!("{kind} factory version"), version)?,
            description: read_str(path, &format!("{kind} factory description"), description)?,
            path: shared_path.clone(),
            handle: FactoryHandle::Local(FactoryPtr(raw)),
        });
    }
    Ok(out)
}

/// True when the function-pointer field at `offset` bytes into `base` is null. Reads the word
/// without forming a reference: a null `fn` pointer is not a valid Rust value.
///
/// # Safety
/// `base + offset` must be readable for one pointer-sized word.
pub(crate) unsafe fn null_fn_at(base: *const u8, offset: usize) -> bool {
    // SAFETY: the caller guarantees the word is readable; it is read as a raw pointer, which any bits are.
    unsafe { base.add(offset).cast::<*const ()>().read_unaligned() }.is_null()
}

/// The names of the listed function-pointer fields of `*ptr` that are null.
macro_rules! null_fn_fields {
    ($ptr:expr, $ty:ty, [$($field:ident),* $(,)?]) => {{
        let base = $ptr as *const u8;
        let mut nulls: Vec<&'static str> = Vec::new();
        // SAFETY: the caller checked that `ptr` is non-null and its struct_size covers the 1.0 layout, where all
        // the listed fields live.
        $(if unsafe { $crate::plugin_host::loader::null_fn_at(base, core::mem::offset_of!($ty, $field)) } {
            nulls.push(stringify!($field));
        })*
        nulls
    }};
}
pub(crate) use null_fn_fields;

/// Implements [`super::call::Vtable`] for an ABI vtable struct: its kind for messages and the
/// function-pointer fields to check for null (`destroy` first: every vtable starts with it).
macro_rules! abi_vtable {
    ($ty:ty, $kind:literal, [$($field:ident),* $(,)?]) => {
        $crate::plugin_host::loader::abi_vtable!($ty, $kind, core::mem::size_of::<$ty>(), [$($field),*]);
    };
    ($ty:ty, $kind:literal, $min_size:expr, [$($field:ident),* $(,)?]) => {
        impl $crate::plugin_host::call::Vtable for $ty {
            const KIND: &'static str = $kind;
            const MIN_SIZE: usize = $min_size;
            fn null_fields(vt: *const Self) -> Vec<&'static str> {
                $crate::plugin_host::loader::null_fn_fields!(vt, $ty, [$($field),*])
            }
            unsafe fn destroy_of(vt: *const Self) -> unsafe extern "C" fn(augur_plugin::abi::AugurInstance) {
                // SAFETY: the caller guarantees the table's layout and a non-null `destroy`; only that field is
                // read.
                unsafe { core::ptr::addr_of!((*vt).destroy).read() }
            }
        }
    };
}
pub(crate) use abi_vtable;

fn null_create(path: &Path, kind: &str, entry: *const u8) -> LoadError {
    // SAFETY: `entry` is a checked table entry; its id string sits at a fixed offset in every 1.x version.
    let id = unsafe { entry.add(core::mem::offset_of!(AugurEnvFactory, id)).cast::<AugurStr>().read_unaligned() };
    let id = read_str(path, "factory id", id).unwrap_or_default();
    LoadError::Malformed {
        path: path.into(),
        reason: format!("{kind} factory '{id}' has a null `create` function pointer"),
    }
}

/// Loads `path` for use with `mode`: in-process (`none`), or described by a child process and
/// served from one (`plugin`, `instance`), so none of its code runs in the host.
pub fn load_plugin_as(path: &Path, mode: Isolation) -> Result<PluginLibrary, LoadError> {
    if mode == Isolation::None {
        return load_plugin(path);
    }
    if !path.is_file() {
        return Err(LoadError::NotFound { path: path.into() });
    }
    let summary =
        super::isolation::client_describe(path).map_err(|message| LoadError::InChild { path: path.into(), message })?;
    let shared_path = Arc::new(path.to_path_buf());
    let iso = IsolatedPlugin::new(shared_path.clone(), mode);
    fn isolated<T>(
        list: Vec<super::isolation::server::FactorySummary>,
        path: &Arc<PathBuf>,
        iso: &Arc<IsolatedPlugin>,
    ) -> Vec<Factory<T>> {
        list.into_iter()
            .map(|f| Factory {
                id: f.id,
                demonstrator: f.demonstrator,
                version: f.version,
                description: f.description,
                path: path.clone(),
                handle: FactoryHandle::Isolated(iso.clone()),
            })
            .collect()
    }
    let envs = isolated(summary.envs, &shared_path, &iso);
    let models = isolated(summary.models, &shared_path, &iso);
    Ok(PluginLibrary {
        path: path.into(),
        name: summary.name,
        version: summary.version,
        abi: summary.abi,
        envs,
        models,
    })
}

/// Loads `path` as a plugin. The library is leaked on success and on failure alike, since it
/// may already have run code that must not be unloaded.
pub fn load_plugin(path: &Path) -> Result<PluginLibrary, LoadError> {
    if !path.is_file() {
        return Err(LoadError::NotFound { path: path.into() });
    }
    // A crash in the library's initialisers or entry point is named by the fatal-signal handler.
    let who = format!("plugin file {}", path.display());
    let in_flight = super::fatal::InFlight::enter(&who, "dlopen (its initialisers)");
    // An absolute path, so that a bare file name means the file here, not a library search.
    // SAFETY: loading runs the library's initialisers; we only load files the user configured
    // (plugin folders, --plugin), never a path a plugin or a file names.
    let lib = unsafe { libloading::Library::new(std::path::absolute(path).unwrap_or_else(|_| path.to_path_buf())) }
        .map_err(|e| LoadError::NotASharedLibrary { path: path.into(), reason: e.to_string() })?;
    let lib: &'static libloading::Library = Box::leak(Box::new(lib));
    // SAFETY: the ABI fixes this symbol's type as `AugurEntryFn`; the library is leaked, so the pointer stays valid.
    let entry: AugurEntryFn = unsafe { lib.get::<AugurEntryFn>(AUGUR_ENTRY_SYMBOL.as_bytes()) }
        .map(|s| *s)
        .map_err(|_| LoadError::MissingEntry { path: path.into() })?;
    drop(in_flight);
    let _in_flight = super::fatal::InFlight::enter(&who, "augur_plugin_entry or the descriptor it returns");
    // SAFETY: the entry point takes no arguments and is [thread-safe, fast, no side effects] per the ABI.
    let desc = unsafe { entry() };
    // SAFETY: the entry point's result is a descriptor of this never-unloaded plugin, or null.
    unsafe { read_descriptor(path, desc) }
}

/// Reads and checks a descriptor (the version gate, sizes, strings, factory tables, ids).
///
/// # Safety
/// `desc` is null or points to a descriptor whose pointers (strings, tables of the stated
/// counts) stay valid for the process's life.
pub(crate) unsafe fn read_descriptor(
    path: &Path,
    desc: *const AugurPluginDescriptor,
) -> Result<PluginLibrary, LoadError> {
    if desc.is_null() {
        return Err(LoadError::EntryFailed { path: path.into() });
    }
    if !desc.is_aligned() {
        return Err(LoadError::Malformed {
            path: path.into(),
            reason: format!("descriptor at {desc:p} is misaligned"),
        });
    }
    // The first three fields are at fixed offsets in every version: read them before anything.
    // SAFETY: `desc` is non-null (checked above), and these first three fields sit at the same offsets in every
    // ABI version.
    let (major, minor, size) = unsafe { ((*desc).abi_major, (*desc).abi_minor, (*desc).struct_size as usize) };
    let host = (AUGUR_ABI_MAJOR, AUGUR_ABI_MINOR);
    if major != AUGUR_ABI_MAJOR {
        return Err(LoadError::AbiMajorMismatch { path: path.into(), plugin: (major, minor), host });
    }
    if size < DESCRIPTOR_V1_0_SIZE {
        return Err(LoadError::Malformed {
            path: path.into(),
            reason: format!("descriptor struct_size {size} is below the ABI 1.0 size {DESCRIPTOR_V1_0_SIZE}"),
        });
    }
    // SAFETY: same major, and `struct_size` covers the whole 1.0 layout (checked above); the descriptor is 'static.
    let d = unsafe { &*desc };
    let name = read_str(path, "plugin name", d.name)?;
    let version = read_str(path, "plugin version", d.version)?;
    let shared_path = Arc::new(path.to_path_buf());

    // SAFETY: table pointers and counts come from a checked 1.x descriptor of a 'static plugin.
    let envs: Vec<EnvFactory> =
        unsafe { local_factories(path, &shared_path, d.env_factories, d.env_factory_count, ENV_FACTORY_V1_0_SIZE)? };
    // SAFETY: as for the env table.
    let models: Vec<ModelFactory> = unsafe {
        local_factories(path, &shared_path, d.model_factories, d.model_factory_count, MODEL_FACTORY_V1_0_SIZE)?
    };
    let mut seen = std::collections::HashSet::new();
    for id in envs.iter().map(|f| &f.id).chain(models.iter().map(|f| &f.id)) {
        if id.is_empty() {
            return Err(LoadError::Malformed { path: path.into(), reason: "a factory has an empty id".into() });
        }
        if !seen.insert(id.clone()) {
            return Err(LoadError::Malformed { path: path.into(), reason: format!("factory id '{id}' appears twice") });
        }
    }
    Ok(PluginLibrary { path: path.into(), name, version, abi: (major, minor), envs, models })
}

/// A descriptor built from fuzzer bytes, in memory that lives for the process (leaked), so
/// [`read_descriptor`] can be fuzzed without a shared library: every field the reader checks
/// (versions, sizes, counts, string bytes and lengths, null pointers) comes from `bytes`;
/// pointers and counts stay within the memory built here, since no reader can check those.
/// A factory `create` that refuses every instance, for either factory kind (`F`, `V`: the
/// factory and vtable types): descriptors built by the fuzzer and the tests only need to be
/// read, never instantiated.
unsafe extern "C" fn refuse<F, V>(
    _: *const F,
    _: AugurStr,
    _: *mut AugurInstance,
    _: *mut *const V,
    _: *const AugurWriter,
) -> AugurStatus {
    AugurStatus::ERROR
}

#[doc(hidden)]
pub fn fuzz_descriptor(bytes: &[u8]) -> Result<usize, String> {
    let mut b = FuzzBytes { data: bytes, at: 0 };
    let abi_major = if b.one_in(8) { b.word(2) as u16 } else { AUGUR_ABI_MAJOR };
    let abi_minor = b.word(1) as u16;
    let struct_size = match b.word(1) % 4 {
        0 => b.word(2) as u32,
        _ => core::mem::size_of::<AugurPluginDescriptor>() as u32,
    };
    let (name, version) = (b.string(), b.string());
    let env_count = b.word(1) as usize % 4;
    let model_count = b.word(1) as usize % 4;
    // struct_size is the tables' stride, which no reader can check: it varies only where a single
    // entry makes the stride moot.
    let envs: Vec<AugurEnvFactory> = (0..env_count.max(1))
        .map(|_| AugurEnvFactory {
            struct_size: if env_count == 1 && b.one_in(8) {
                b.word(2) as u32
            } else {
                core::mem::size_of::<AugurEnvFactory>() as u32
            },
            id: b.string(),
            version: b.string(),
            description: b.string(),
            user_data: core::ptr::null(),
            create: refuse::<AugurEnvFactory, AugurEnvVtable>,
            demonstrator: core::ptr::null(),
        })
        .collect();
    let models: Vec<AugurModelFactory> = (0..model_count.max(1))
        .map(|_| AugurModelFactory {
            struct_size: if model_count == 1 && b.one_in(8) {
                b.word(2) as u32
            } else {
                core::mem::size_of::<AugurModelFactory>() as u32
            },
            id: b.string(),
            version: b.string(),
            description: b.string(),
            user_data: core::ptr::null(),
            create: refuse::<AugurModelFactory, AugurModelVtable>,
        })
        .collect();
    let envs: &'static mut [AugurEnvFactory] = Box::leak(envs.into_boxed_slice());
    let models: &'static mut [AugurModelFactory] = Box::leak(models.into_boxed_slice());
    // A null `create`, written as raw bytes (a null fn pointer is no Rust value).
    if b.one_in(8) && env_count > 0 {
        let i = b.word(1) as usize % env_count;
        // SAFETY: the entry exists (i < env_count <= len) and `create` is a pointer-sized field inside it.
        unsafe {
            (core::ptr::addr_of_mut!(envs[i]) as *mut u8)
                .add(core::mem::offset_of!(AugurEnvFactory, create))
                .cast::<usize>()
                .write_unaligned(0)
        };
    }
    let null_env_table = b.one_in(16);
    let desc = Box::leak(Box::new(AugurPluginDescriptor {
        abi_major,
        abi_minor,
        struct_size,
        name,
        version,
        env_factories: if null_env_table { core::ptr::null() } else { envs.as_ptr() },
        env_factory_count: env_count,
        model_factories: models.as_ptr(),
        model_factory_count: model_count,
    }));
    // SAFETY: every pointer in `desc` points into leaked memory of the stated sizes (or is null).
    unsafe { read_descriptor(Path::new("<fuzz>"), desc) }
        .map(|p| p.envs.len() + p.models.len())
        .map_err(|e| e.to_string())
}

/// Fuzzer bytes read in order; past the end they read as zeros.
struct FuzzBytes<'a> {
    data: &'a [u8],
    at: usize,
}

impl FuzzBytes<'_> {
    fn word(&mut self, n: usize) -> u64 {
        let mut v = 0u64;
        for i in 0..n {
            v |= (self.data.get(self.at).copied().unwrap_or(0) as u64) << (8 * i);
            self.at += 1;
        }
        v
    }

    /// True for one byte value in `n`.
    fn one_in(&mut self, n: u64) -> bool {
        self.word(1).is_multiple_of(n)
    }

    /// A string: a length byte, a "null pointer" flag, then that many bytes (leaked).
    fn string(&mut self) -> AugurStr {
        let len = self.word(1) as usize % 24;
        let null = self.one_in(16);
        let text: Vec<u8> = (0..len).map(|_| self.word(1) as u8).collect();
        let text: &'static [u8] = Box::leak(text.into_boxed_slice());
        let keep_len = !null || self.word(1) % 2 == 1;
        AugurStr { ptr: if null { core::ptr::null() } else { text.as_ptr() }, len: if keep_len { len } else { 0 } }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn descriptor_with_model_stride(stride: u32) -> Result<PluginLibrary, LoadError> {
        let entry = |id: &'static str| AugurModelFactory {
            struct_size: stride,
            id: AugurStr::from_static(id),
            version: AugurStr::from_static("1"),
            description: AugurStr::EMPTY,
            user_data: core::ptr::null(),
            create: refuse::<AugurModelFactory, AugurModelVtable>,
        };
        let table: &'static [AugurModelFactory] = Box::leak(Box::new([entry("a"), entry("b")]));
        let desc: &'static AugurPluginDescriptor = Box::leak(Box::new(AugurPluginDescriptor {
            abi_major: AUGUR_ABI_MAJOR,
            abi_minor: AUGUR_ABI_MINOR,
            struct_size: core::mem::size_of::<AugurPluginDescriptor>() as u32,
            name: AugurStr::from_static("t"),
            version: AugurStr::from_static("1"),
            env_factories: core::ptr::null(),
            env_factory_count: 0,
            model_factories: table.as_ptr(),
            model_factory_count: table.len(),
        }));
        // SAFETY: the descriptor and its table are leaked, so 'static; the table holds two entries of the full size,
        // and a stride above that is refused before any entry past the first is read.
        unsafe { read_descriptor(Path::new("t.so"), desc) }
    }

    #[test]
    fn a_stride_that_breaks_alignment_is_refused() {
        let size = core::mem::size_of::<AugurModelFactory>() as u32;
        let lib = descriptor_with_model_stride(size).expect("the table's own size loads");
        assert_eq!(lib.models.len(), 2);
        let err = descriptor_with_model_stride(size - 4).expect_err("a stride below the 1.0 size or misaligned");
        assert!(err.to_string().contains("alignment") || err.to_string().contains("below"), "{err}");
        let err = descriptor_with_model_stride(size - 1).expect_err("a misaligned stride");
        assert!(err.to_string().contains("not a multiple of the entry's alignment"), "{err}");
    }
}
