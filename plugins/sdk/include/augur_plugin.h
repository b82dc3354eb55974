/*
 * augur_plugin.h - the augur plugin ABI for C (and C++) authors.
 *
 * This header is the C twin of plugins/sdk/src/abi.rs; the two must agree field for field
 * (plugins/sdk/tests/c_header_layout.rs checks sizes, offsets and constants). A plugin is a
 * shared library that exports one symbol, AUGUR_ENTRY_SYMBOL ("augur_plugin_entry"), of type
 * AugurEntryFn, returning a static AugurPluginDescriptor that lists env and model factories.
 *
 * Rules
 * - Versioning. The host refuses a plugin whose abi_major differs from its own. Minor versions
 *   only append fields: every struct that can grow starts with struct_size (set it to
 *   sizeof(the struct) you compiled against), and a reader never touches a field past
 *   struct_size. Build against the header of the oldest host you want to support.
 * - Memory. The host allocates every output buffer (AugurF32Mut, AugurStepResult, ...).
 *   Strings, JSON and byte streams leave the plugin through AugurWriter callbacks, which copy:
 *   keep no pointer you were handed after the call returns. Whatever a plugin allocates
 *   (instances) it frees in its own destroy.
 * - Panics. Nothing may unwind across the boundary (no C++ exceptions, no longjmp out). A
 *   plugin that hits an internal failure returns AUGUR_STATUS_PANIC, after which the instance
 *   is poisoned: the host only calls destroy on it (answer AUGUR_STATUS_POISONED otherwise).
 * - Errors. Every fallible function takes a last `error` writer; on a non-OK status the plugin
 *   writes a human-readable message there. Writers may be NULL: check before calling.
 * - Lifetime. Plugins are never unloaded, so descriptors, factories and vtables are static.
 * - Strings (AugurStr) are UTF-8, pointer + length, NOT NUL-terminated; ptr may be NULL only
 *   when len is 0. JSON arguments (config, options) are an object, or empty for none.
 *
 * Thread tags, as in CLAP:
 *   [thread-safe] may be called from any thread, concurrently.
 *   [instance]    may be called from any thread, but never concurrently on the same instance.
 *   [same thread] a host callback; call it only on the thread, and during the call, that
 *                 handed it to you.
 */
#ifndef AUGUR_PLUGIN_H
#define AUGUR_PLUGIN_H
#pragma once

#include <stddef.h>
#include <stdint.h>
#include <string.h>

#ifdef __cplusplus
extern "C" {
#endif

/* ABI major version: a host and a plugin with different majors refuse each other. */
#define AUGUR_ABI_MAJOR 1
/* ABI minor version: plugins with a minor at most the host's load; newer fields are skipped. */
#define AUGUR_ABI_MINOR 2
/* The one symbol every plugin exports: const AugurPluginDescriptor* augur_plugin_entry(void). */
#define AUGUR_ENTRY_SYMBOL "augur_plugin_entry"

/* Marks the entry point as exported (also under -fvisibility=hidden). */
#if defined(_WIN32) || defined(__CYGWIN__)
#define AUGUR_EXPORT __declspec(dllexport)
#elif defined(__GNUC__) || defined(__clang__)
#define AUGUR_EXPORT __attribute__((visibility("default")))
#else
#define AUGUR_EXPORT
#endif

/* Status code returned by every fallible ABI function (Rust: AugurStatus(i32)). */
typedef int32_t AugurStatus;
#define AUGUR_STATUS_OK 0
/* The call failed; the message went to the error writer. The instance stays usable. */
#define AUGUR_STATUS_ERROR 1
/* An argument has the wrong size, shape, dtype or content (e.g. a wrong-sized action). */
#define AUGUR_STATUS_INVALID_ARGUMENT 2
/* The plugin panicked (or crashed internally); the instance is now poisoned. */
#define AUGUR_STATUS_PANIC 3
/* The instance panicked earlier; only destroy may be called. */
#define AUGUR_STATUS_POISONED 4
/* The instance does not implement this function (e.g. no simulator state). */
#define AUGUR_STATUS_UNSUPPORTED 5
/* Host-side only, never returned by a plugin: the isolated process running the instance died
 * or hung during the call, so the instance is gone. */
#define AUGUR_STATUS_CRASHED 6
/* ABI 1.1, from train_step: the loss was not finite and no update was made; the instance stays usable. */
#define AUGUR_STATUS_DIVERGED 7

/* A borrowed UTF-8 string: not NUL-terminated; ptr may be NULL only when len is 0.
 * (Rust declares ptr as *const u8; char and uint8_t pointers have the same ABI.) */
typedef struct AugurStr {
    const char* ptr;
    size_t len;
} AugurStr;

/* A borrowed byte buffer (simulator state, checkpoint bytes). */
typedef struct AugurBytes {
    const uint8_t* ptr;
    size_t len;
} AugurBytes;

/* A borrowed, read-only f32 vector. */
typedef struct AugurF32View {
    const float* ptr;
    size_t len;
} AugurF32View;

/* A host-owned, writable f32 vector the plugin fills (exactly len values). */
typedef struct AugurF32Mut {
    float* ptr;
    size_t len;
} AugurF32Mut;

/* A host-owned sink for bytes or UTF-8 text. write may be called any number of times; the
 * pieces concatenate. The host copies; the plugin keeps no pointer after the call returns. */
typedef struct AugurWriter {
    void* ctx;
    /* [same thread] Appends len bytes; ptr is borrowed (plugin's), the host copies it. */
    void (*write)(void* ctx, const uint8_t* ptr, size_t len);
} AugurWriter;

/* A host-owned byte source (checkpoint loading). Streams may return fewer bytes than asked. */
typedef struct AugurReader {
    void* ctx;
    /* [same thread] Reads up to cap bytes into plugin-owned buf; returns the count, 0 at end of stream, <0 on I/O error. */
    int64_t (*read)(void* ctx, uint8_t* buf, size_t cap);
} AugurReader;

/* Element type of an AugurTensor (Rust: AugurDType(u32)). */
typedef uint32_t AugurDType;
#define AUGUR_DTYPE_F32 0u
#define AUGUR_DTYPE_I64 1u
/* One byte per element, 0 or 1 (masks). */
#define AUGUR_DTYPE_BOOL 2u

/* A borrowed, contiguous row-major tensor (DLPack-like, without strides). */
typedef struct AugurTensor {
    AugurDType dtype;
    uint32_t ndim;
    /* ndim dimension sizes. */
    const int64_t* shape;
    const void* data;
    /* Byte length of data; equals product(shape) x dtype size. */
    size_t byte_len;
} AugurTensor;

/* A tensor with a name (a batch field such as "states", or a prediction such as "future"). */
typedef struct AugurNamedTensor {
    AugurStr name;
    AugurTensor tensor;
} AugurNamedTensor;

/* A host-owned sink for named tensors (predict outputs). The host copies. */
typedef struct AugurTensorSink {
    void* ctx;
    /* [same thread] Receives one named tensor; name and tensor are borrowed, the host copies. */
    void (*put)(void* ctx, AugurStr name, const AugurTensor* tensor);
} AugurTensorSink;

/* A host-owned sink for scalar metrics (train_step outputs such as "loss"). */
typedef struct AugurMetricSink {
    void* ctx;
    /* [same thread] Receives one metric; name is borrowed, the host copies. */
    void (*put)(void* ctx, AugurStr name, double value);
} AugurMetricSink;

/* What an overlay point means when an env draws it in render_text (Rust: AugurOverlayKind(u32)). */
typedef uint32_t AugurOverlayKind;
/* A model's predicted future state (e.g. PCDT's decoder output). */
#define AUGUR_OVERLAY_PREDICTED 0u
/* A position the agent actually visited. */
#define AUGUR_OVERLAY_TRAIL 1u
/* A goal. */
#define AUGUR_OVERLAY_GOAL 2u
/* A user cursor (e.g. picking a goal on the maze). */
#define AUGUR_OVERLAY_CURSOR 3u

/* A point, in the env's world frame, to draw over render_text output. */
typedef struct AugurOverlayPoint {
    float x;
    float y;
    float z;
    AugurOverlayKind kind;
} AugurOverlayPoint;

/* Result scalars of one env step; the observation goes to a separate buffer. */
typedef struct AugurStepResult {
    double reward;
    /* 1 when the MDP reached a terminal state (e.g. the goal), else 0. */
    uint8_t terminated;
    /* 1 when the episode was cut off (time limit), else 0. */
    uint8_t truncated;
} AugurStepResult;

/* Opaque plugin-owned instance pointer. */
typedef void* AugurInstance;

/* The functions of an environment instance. The host owns every buffer and writer passed in;
 * the plugin owns the instance. */
typedef struct AugurEnvVtable {
    uint32_t struct_size; /* sizeof(AugurEnvVtable) */
    /* [instance] Frees the instance; allowed once, also after a panic; plugin frees what it allocated. */
    void (*destroy)(AugurInstance env);
    /* [instance] Writes the spec JSON (see spec.rs EnvSpec) to out; host owns out and error. */
    AugurStatus (*spec)(AugurInstance env, const AugurWriter* out, const AugurWriter* error);
    /* [instance] Starts an episode from seed (seeds the env's RNG), writes the first observation to host-owned obs_out (len = observation dim) and an info JSON object to info; options is a borrowed JSON object or empty. */
    AugurStatus (*reset)(AugurInstance env, uint64_t seed, AugurStr options, AugurF32Mut obs_out,
                         const AugurWriter* info, const AugurWriter* error);
    /* [instance] Applies borrowed action (len = action dim, else INVALID_ARGUMENT), writes the next observation to host-owned obs_out, the scalars to host-owned result and an info JSON object to info. */
    AugurStatus (*step)(AugurInstance env, AugurF32View action, AugurF32Mut obs_out,
                        AugurStepResult* result, const AugurWriter* info, const AugurWriter* error);
    /* [instance, on each of envs; all distinct, one shape] Steps count distinct instances of this same vtable and the same dims (e.g. in parallel): envs[i] takes actions[i*act_dim..], writes host-owned obs_out[i*obs_dim..] and results[i]; no info JSON; on error no instance is left half-stepped unless the message says which. */
    AugurStatus (*step_batch)(const AugurInstance* envs, size_t count, AugurF32View actions,
                              AugurF32Mut obs_out, AugurStepResult* results, const AugurWriter* error);
    /* [instance] Sets the goal the episode is judged against from borrowed goal (len = goal dim); copy it. */
    AugurStatus (*set_goal)(AugurInstance env, AugurF32View goal, const AugurWriter* error);
    /* [instance] Writes the current goal to host-owned goal_out (len = goal dim). */
    AugurStatus (*get_goal)(AugurInstance env, AugurF32Mut goal_out, const AugurWriter* error);
    /* [instance] Writes the full state (simulator, goal, step count, RNG) as opaque bytes to out, such that set_state of them makes later steps bit-identical; UNSUPPORTED if none. */
    AugurStatus (*get_state)(AugurInstance env, const AugurWriter* out, const AugurWriter* error);
    /* [instance] Restores borrowed bytes from get_state of an instance of the same factory and config; copy what you keep. */
    AugurStatus (*set_state)(AugurInstance env, AugurBytes state, const AugurWriter* error);
    /* [instance] Writes to out a text picture of at most rows lines of at most cols characters (UTF-8, lines separated by '\n'), drawing the borrowed overlay[0..overlay_len] points over the scene. */
    AugurStatus (*render_text)(AugurInstance env, uint32_t cols, uint32_t rows,
                               const AugurOverlayPoint* overlay, size_t overlay_len,
                               const AugurWriter* out, const AugurWriter* error);
} AugurEnvVtable;

/* The functions of a model instance. The host owns every buffer, tensor and sink passed in;
 * the plugin owns the instance. */
typedef struct AugurModelVtable {
    uint32_t struct_size; /* sizeof(AugurModelVtable) */
    /* [instance] Frees the instance; allowed once, also after a panic; plugin frees what it allocated. */
    void (*destroy)(AugurInstance model);
    /* [instance] Writes the description JSON (see spec.rs ModelDescription: training phases, the batch fields each needs, the context fields act/predict need) to out. */
    AugurStatus (*describe)(AugurInstance model, const AugurWriter* out, const AugurWriter* error);
    /* [instance] One optimisation step of phase on the borrowed batch fields[0..count]; reports scalar metrics (at least "loss") to host-owned metrics. */
    AugurStatus (*train_step)(AugurInstance model, AugurStr phase, const AugurNamedTensor* fields,
                              size_t count, const AugurMetricSink* metrics, const AugurWriter* error);
    /* [instance] Actions for a batch of N contexts (leading dim N in every borrowed field), written to host-owned actions_out (len N x action dim). */
    AugurStatus (*act)(AugurInstance model, const AugurNamedTensor* fields, size_t count,
                       AugurF32Mut actions_out, const AugurWriter* error);
    /* [instance] Named output tensors for the borrowed contexts (e.g. "future_states", "latents"), put into host-owned out, which copies. */
    AugurStatus (*predict)(AugurInstance model, const AugurNamedTensor* fields, size_t count,
                           const AugurTensorSink* out, const AugurWriter* error);
    /* [instance] Writes weights and training state as a byte stream to host-owned out. */
    AugurStatus (*save)(AugurInstance model, const AugurWriter* out, const AugurWriter* error);
    /* [instance] Reads from host-owned input a stream written by save of a model of the same factory and config. */
    AugurStatus (*load)(AugurInstance model, const AugurReader* input, const AugurWriter* error);
} AugurModelVtable;

struct AugurEnvFactory;
struct AugurModelFactory;
struct AugurDemonstratorFactory;

/* ABI 1.1: bits of AugurDemonstratorVtable.observe's flags_out. */
#define AUGUR_DEMO_NEW_GOAL 1      /* goal_out holds a new goal for the env */
#define AUGUR_DEMO_EPISODE_OVER 2  /* done with the episode: the host ends it here (a timeout) */

/* ABI 1.2: one episode lent to a demonstrator's relabel, row-major arrays of `rows` rows, all
 * host-owned: obs, next_obs (rows x obs dim), goals (rows x goal dim) and extras (rows x extras
 * width) are rewritten in place; rewards and terminals (rows, 0/1), kind (in: the source's
 * episode kind, out: this variant's), rows_kept (1..rows) and success (as end_episode) are
 * outputs. */
typedef struct AugurRelabelEpisode {
    uint64_t rows;
    AugurF32Mut obs;
    AugurF32Mut next_obs;
    AugurF32Mut goals;
    AugurF32Mut extras;
    AugurF32Mut rewards;
    AugurF32Mut terminals;
    uint32_t kind;
    uint64_t rows_kept;
    int32_t success;
} AugurRelabelEpisode;

/* ABI 1.1: a scripted demonstrator instance, one collection in one env. The host owns the loop,
 * the env and the file. Per episode: plan, (host resets the env), begin, then act and observe
 * once per step, then end_episode. */
typedef struct AugurDemonstratorVtable {
    uint32_t struct_size; /* sizeof(AugurDemonstratorVtable) */
    /* [instance] Frees the instance. Allowed once, also after a panic. */
    void (*destroy)(AugurInstance demo);
    /* [instance] Writes the info JSON (variant, description, kinds, reset_options, extra_infos, default_episodes, default_obs_noise, relabel, continue_after_terminal, 1.2: relabel_source, independent_episodes) to host-owned out. */
    AugurStatus (*describe)(AugurInstance demo, const AugurWriter* out, const AugurWriter* error);
    /* [instance] Plans episode index of about planned (the first index is 0 unless the info says independent_episodes): writes {"kind": k, "options": [["key", [numbers]], ...]} to host-owned out. */
    AugurStatus (*plan)(AugurInstance demo, uint64_t index, uint64_t planned, const AugurWriter* out,
                        const AugurWriter* error);
    /* [instance] The env was reset: borrowed first observation (with the host's noise), the env's goal, the reset info JSON. */
    AugurStatus (*begin)(AugurInstance demo, AugurF32View obs, AugurF32View goal, AugurStr info,
                         const AugurWriter* error);
    /* [instance] The action for step (0-based) of borrowed obs (clean_obs: without noise) into host-owned action_out, the step's extra infos (widths concatenated, pre-zeroed) into extras_out. */
    AugurStatus (*act)(AugurInstance demo, AugurF32View obs, AugurF32View clean_obs, uint64_t step,
                       AugurF32Mut action_out, AugurF32Mut extras_out, const AugurWriter* error);
    /* [instance] After each step: borrowed next observation, ended = 1 on the episode's last step; sets flags in host-owned *flags_out (a new goal goes to goal_out). */
    AugurStatus (*observe)(AugurInstance demo, AugurF32View next_obs, uint8_t ended, AugurF32Mut goal_out,
                           uint32_t* flags_out, const AugurWriter* error);
    /* [instance] The episode ended: *success_out = 1 succeeded, 0 failed, -1 the host's rule. */
    AugurStatus (*end_episode)(AugurInstance demo, int32_t* success_out, const AugurWriter* error);
    /* [instance] ABI 1.2, optional (NULL unless describe names a relabel_source; outside episodes): rewrites one episode of a relabel_source file as this variant's, in the host-owned *episode (see AugurRelabelEpisode). */
    AugurStatus (*relabel)(AugurInstance demo, AugurRelabelEpisode* episode, const AugurWriter* error);
} AugurDemonstratorVtable;

/* [thread-safe] ABI 1.1: creates a demonstrator for one collection in instances of env_factory.
 * config is a borrowed JSON object {"variant": ..., "seed": ..., "spec": <the env's spec>}. */
typedef AugurStatus (*AugurDemonstratorCreateFn)(const struct AugurDemonstratorFactory* factory,
                                                 const struct AugurEnvFactory* env_factory, AugurStr config,
                                                 AugurInstance* instance_out,
                                                 const AugurDemonstratorVtable** vtable_out,
                                                 const AugurWriter* error);

/* ABI 1.1: the scripted demonstrator an env factory offers. Static, plugin-owned. */
typedef struct AugurDemonstratorFactory {
    uint32_t struct_size; /* sizeof(AugurDemonstratorFactory) */
    /* Static JSON: {"variants": [...], "default_variant": "...", "description": "...", "env_config": {...}}. */
    AugurStr offer;
    /* Plugin-private data for create (may be NULL). */
    const void* user_data;
    /* [thread-safe] See AugurDemonstratorCreateFn. */
    AugurDemonstratorCreateFn create;
} AugurDemonstratorFactory;

/* [thread-safe] Creates an env of factory (the entry's own struct, so one function can serve
 * many ids). Writes the plugin-owned instance and its static vtable to the host-owned out
 * pointers. config is a borrowed JSON object, or empty for defaults. */
typedef AugurStatus (*AugurEnvCreateFn)(const struct AugurEnvFactory* factory, AugurStr config,
                                        AugurInstance* instance_out,
                                        const AugurEnvVtable** vtable_out,
                                        const AugurWriter* error);

/* [thread-safe] Creates a model, as AugurEnvCreateFn. config carries the env dims and
 * hyperparameters. */
typedef AugurStatus (*AugurModelCreateFn)(const struct AugurModelFactory* factory, AugurStr config,
                                          AugurInstance* instance_out,
                                          const AugurModelVtable** vtable_out,
                                          const AugurWriter* error);

/* One environment kind a plugin offers, e.g. antmaze-large-play-v2. Static, plugin-owned. */
typedef struct AugurEnvFactory {
    uint32_t struct_size; /* sizeof(AugurEnvFactory) */
    AugurStr id;
    AugurStr version;
    AugurStr description;
    /* Plugin-private data for create (may be NULL). */
    const void* user_data;
    /* [thread-safe] See AugurEnvCreateFn; the plugin owns the instance it creates. */
    AugurEnvCreateFn create;
    /* ABI 1.1: the env's demonstrator (static), or NULL for none. Read only when struct_size covers it. */
    const AugurDemonstratorFactory* demonstrator;
} AugurEnvFactory;

/* One model kind a plugin offers, e.g. pcdt. Static, plugin-owned. */
typedef struct AugurModelFactory {
    uint32_t struct_size; /* sizeof(AugurModelFactory) */
    AugurStr id;
    AugurStr version;
    AugurStr description;
    /* Plugin-private data for create (may be NULL). */
    const void* user_data;
    /* [thread-safe] See AugurModelCreateFn; the plugin owns the instance it creates. */
    AugurModelCreateFn create;
} AugurModelFactory;

/* What augur_plugin_entry returns. The first three fields never move, in any version. */
typedef struct AugurPluginDescriptor {
    uint16_t abi_major;   /* AUGUR_ABI_MAJOR */
    uint16_t abi_minor;   /* AUGUR_ABI_MINOR */
    uint32_t struct_size; /* sizeof(AugurPluginDescriptor) */
    AugurStr name;
    AugurStr version;
    const AugurEnvFactory* env_factories;
    size_t env_factory_count;
    const AugurModelFactory* model_factories;
    size_t model_factory_count;
} AugurPluginDescriptor;

/* [thread-safe, fast, no side effects] The entry point's type; returns a static, plugin-owned
 * descriptor. */
typedef const AugurPluginDescriptor* (*AugurEntryFn)(void);

/* The entry point a plugin defines (declared here so definitions get a prototype). */
AUGUR_EXPORT const AugurPluginDescriptor* augur_plugin_entry(void);

/* An AugurStr for a string literal, usable in static initializers: AUGUR_STR_LIT("pcdt"). */
#define AUGUR_STR_LIT(s) { (s), sizeof(s) - 1 }

/* An AugurStr borrowing a NUL-terminated string (NULL gives the empty string). */
static inline AugurStr augur_str(const char* s) {
    AugurStr r;
    r.ptr = s;
    r.len = s ? strlen(s) : 0;
    return r;
}

/* Writes len bytes to w, if w and its callback are set (writers may be NULL). */
static inline void augur_write(const AugurWriter* w, const void* ptr, size_t len) {
    if (w && w->write && (ptr || len == 0)) {
        w->write(w->ctx, (const uint8_t*)ptr, len);
    }
}

/* Writes a NUL-terminated string to w (without the NUL). */
static inline void augur_write_str(const AugurWriter* w, const char* s) {
    if (s) {
        augur_write(w, s, strlen(s));
    }
}

#ifdef __cplusplus
} /* extern "C" */
#endif

#endif /* AUGUR_PLUGIN_H */
