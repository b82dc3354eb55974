/*
 * c-linear-policy: an example augur *model* plugin in plain C (libc + libm only).
 *
 * A goal-conditioned linear policy (GCBC with no hidden layer): a_t = W [s_t; g] + b, trained
 * on the mean squared error to the dataset's actions by SGD with momentum. Small enough to read
 * in one sitting; everything a model plugin must do is here:
 *   describe     one training phase "policy" reading the batch fields states [B, 1, obs],
 *                goals [B, goal] and actions [B, 1, act] (a context of k = 1), act/predict
 *                reading states and goals, predict returning "action" [B, act]
 *   train_step   one SGD step, reporting the metric "loss" (the host requires it)
 *   act          N contexts -> N x act actions
 *   save/load    a safetensors stream with one F32 tensor "params" (the host embeds it in its
 *                checkpoints, so it must be safetensors)
 * config        {"observation_dim", "action_dim", "goal_dim"} (always given, possibly the
 *                placeholder 1 before the host knows the data), optional "lr" (0.05),
 *                "momentum" (0.9), "seed" (0); other keys (env_spec, device, ...) are ignored
 *
 * Build:
 *   cc -std=c99 -Wall -Wextra -pedantic -shared -fPIC -I plugins/sdk/include \
 *      plugins/examples/c-linear-policy/linear.c -o libaugur_c_linear.so -lm
 */
#include "augur_plugin.h"

#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#define LIN_ID "c-linear-policy"
#define LIN_VERSION "0.1.0"
#define LIN_MAX_DIM 4096u

typedef struct Linear {
    size_t obs, goal, act;
    double lr, momentum;
    /* act x (obs + goal) weights (row-major), then act biases; and their momentum buffers. */
    float* params;
    float* velocity;
    size_t n_params;
} Linear;

/* ---- small helpers ------------------------------------------------------------------------ */

static AugurStatus lin_fail(const AugurWriter* error, AugurStatus status, const char* fmt, ...)
#if defined(__GNUC__) || defined(__clang__)
    __attribute__((format(printf, 3, 4)))
#endif
    ;

static AugurStatus lin_fail(const AugurWriter* error, AugurStatus status, const char* fmt, ...) {
    char msg[256];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(msg, sizeof msg, fmt, ap);
    va_end(ap);
    augur_write_str(error, msg);
    return status;
}

/* The number after `"key":` in a NUL-terminated JSON object, or `fallback` when absent. Not a
 * JSON parser: enough for a flat config of numbers (the host passes nested objects such as
 * env_spec too, so the key is looked up with its quotes). */
static int lin_json_number(const char* json, const char* key, double fallback, double* out) {
    char pattern[64];
    const char* p;
    char* end;
    snprintf(pattern, sizeof pattern, "\"%s\"", key);
    p = strstr(json, pattern);
    if (p == NULL) {
        *out = fallback;
        return 1;
    }
    p += strlen(pattern);
    while (*p == ' ' || *p == '\t' || *p == '\n' || *p == '\r') {
        p++;
    }
    if (*p != ':') {
        return 0;
    }
    *out = strtod(p + 1, &end);
    return end != p + 1 && isfinite(*out);
}

/* splitmix64 -> a small uniform in [-0.1, 0.1) for the initial weights. */
static float lin_init(uint64_t* s) {
    uint64_t z = (*s += 0x9E3779B97F4A7C15ull);
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
    z ^= z >> 31;
    return (float)(((double)(z >> 11) / 9007199254740992.0) * 0.2 - 0.1);
}

/* The f32 field `name` of fields[0..count], checked to have `ndim` dims and the given sizes (a
 * negative size is any, written to *n). Returns its data or NULL after writing the error. */
static const float* lin_field(const AugurNamedTensor* fields, size_t count, const char* name, uint32_t ndim,
                              const int64_t* want, size_t* n, const AugurWriter* error, AugurStatus* st) {
    size_t i, len = strlen(name);
    uint32_t d;
    for (i = 0; i < count; i++) {
        const AugurTensor* t = &fields[i].tensor;
        if (fields[i].name.len != len || memcmp(fields[i].name.ptr, name, len) != 0) {
            continue;
        }
        if (t->dtype != AUGUR_DTYPE_F32 || t->ndim != ndim) {
            *st = lin_fail(error, AUGUR_STATUS_INVALID_ARGUMENT, "field '%s' must be f32 with %u dims", name, ndim);
            return NULL;
        }
        for (d = 0; d < ndim; d++) {
            if (want[d] >= 0 && t->shape[d] != want[d]) {
                *st = lin_fail(error, AUGUR_STATUS_INVALID_ARGUMENT, "field '%s' has size %lld at dim %u, expected %lld",
                               name, (long long)t->shape[d], d, (long long)want[d]);
                return NULL;
            }
        }
        *n = (size_t)t->shape[0];
        return (const float*)t->data;
    }
    *st = lin_fail(error, AUGUR_STATUS_INVALID_ARGUMENT, "missing field '%s'", name);
    return NULL;
}

/* The contexts' states [N, 1, obs] and goals [N, goal]; N from the states. */
static AugurStatus lin_inputs(const Linear* m, const AugurNamedTensor* fields, size_t count, const float** s,
                              const float** g, size_t* n, const AugurWriter* error) {
    AugurStatus st = AUGUR_STATUS_OK;
    size_t ng = 0;
    int64_t ws[3], wg[2];
    ws[0] = -1;
    ws[1] = 1;
    ws[2] = (int64_t)m->obs;
    *s = lin_field(fields, count, "states", 3, ws, n, error, &st);
    if (*s == NULL) {
        return st;
    }
    wg[0] = (int64_t)*n;
    wg[1] = (int64_t)m->goal;
    *g = lin_field(fields, count, "goals", 2, wg, &ng, error, &st);
    return *g == NULL ? st : AUGUR_STATUS_OK;
}

/* out[0..act] = W [s; g] + b */
static void lin_forward(const Linear* m, const float* s, const float* g, float* out) {
    size_t in = m->obs + m->goal, j, k;
    for (j = 0; j < m->act; j++) {
        const float* w = m->params + j * in;
        double v = m->params[m->act * in + j];
        for (k = 0; k < m->obs; k++) {
            v += (double)w[k] * s[k];
        }
        for (k = 0; k < m->goal; k++) {
            v += (double)w[m->obs + k] * g[k];
        }
        out[j] = (float)v;
    }
}

/* ---- the vtable --------------------------------------------------------------------------- */

#define LIN_SELF(model, error)                                                                   \
    Linear* m = (Linear*)(model);                                                                \
    if (m == NULL) {                                                                             \
        return lin_fail((error), AUGUR_STATUS_INVALID_ARGUMENT, "null instance");               \
    }

static void lin_destroy(AugurInstance model) {
    Linear* m = (Linear*)model;
    if (m != NULL) {
        free(m->params);
        free(m->velocity);
        free(m);
    }
}

static AugurStatus lin_describe(AugurInstance model, const AugurWriter* out, const AugurWriter* error) {
    char buf[2048];
    int n;
    LIN_SELF(model, error);
    /* Shapes use the symbols B (batch), observation_dim, goal_dim, action_dim; the host fills
     * every field a phase or the context lists, by name (plugins/sdk/src/fields.rs). */
    n = snprintf(
        buf, sizeof buf,
        "{\"id\":\"" LIN_ID "\","
        "\"phases\":[{\"name\":\"policy\",\"fields\":["
        "{\"name\":\"states\",\"dtype\":\"f32\",\"shape\":[\"B\",1,\"observation_dim\"],\"description\":\"s_t\"},"
        "{\"name\":\"goals\",\"dtype\":\"f32\",\"shape\":[\"B\",\"goal_dim\"],\"description\":\"the goal\"},"
        "{\"name\":\"actions\",\"dtype\":\"f32\",\"shape\":[\"B\",1,\"action_dim\"],\"description\":\"a_t, the target\"}]}],"
        "\"context\":["
        "{\"name\":\"states\",\"dtype\":\"f32\",\"shape\":[\"B\",1,\"observation_dim\"]},"
        "{\"name\":\"goals\",\"dtype\":\"f32\",\"shape\":[\"B\",\"goal_dim\"]}],"
        "\"predictions\":[{\"name\":\"action\",\"dtype\":\"f32\",\"shape\":[\"B\",\"action_dim\"]}],"
        "\"observation_dim\":%zu,\"action_dim\":%zu,"
        "\"config\":{\"observation_dim\":%zu,\"goal_dim\":%zu,\"action_dim\":%zu,\"k\":1,\"lr\":%g,\"momentum\":%g},"
        "\"parameters\":{\"policy\":%zu}}",
        m->obs, m->act, m->obs, m->goal, m->act, m->lr, m->momentum, m->n_params);
    if (n < 0 || (size_t)n >= sizeof buf) {
        return lin_fail(error, AUGUR_STATUS_ERROR, "description does not fit its buffer");
    }
    augur_write(out, buf, (size_t)n);
    return AUGUR_STATUS_OK;
}

static AugurStatus lin_train_step(AugurInstance model, AugurStr phase, const AugurNamedTensor* fields, size_t count,
                                  const AugurMetricSink* metrics, const AugurWriter* error) {
    const float *s, *g, *target;
    size_t n = 0, nt = 0, i, j, k, in;
    int64_t wa[3];
    float pred[LIN_MAX_DIM];
    float* grad;
    double loss = 0.0;
    AugurStatus st;
    LIN_SELF(model, error);
    if (phase.len != 6 || memcmp(phase.ptr, "policy", 6) != 0) {
        return lin_fail(error, AUGUR_STATUS_INVALID_ARGUMENT, "unknown phase '%.*s' (this model has: policy)",
                        (int)phase.len, phase.len ? phase.ptr : "");
    }
    if ((st = lin_inputs(m, fields, count, &s, &g, &n, error)) != AUGUR_STATUS_OK) {
        return st;
    }
    wa[0] = (int64_t)n;
    wa[1] = 1;
    wa[2] = (int64_t)m->act;
    st = AUGUR_STATUS_OK;
    target = lin_field(fields, count, "actions", 3, wa, &nt, error, &st);
    if (target == NULL) {
        return st;
    }
    if (n == 0) {
        return lin_fail(error, AUGUR_STATUS_INVALID_ARGUMENT, "an empty batch");
    }
    grad = (float*)calloc(m->n_params, sizeof *grad);
    if (grad == NULL) {
        return lin_fail(error, AUGUR_STATUS_ERROR, "out of memory");
    }
    in = m->obs + m->goal;
    for (i = 0; i < n; i++) {
        const float* si = s + i * m->obs;
        const float* gi = g + i * m->goal;
        lin_forward(m, si, gi, pred);
        for (j = 0; j < m->act; j++) {
            double err = (double)pred[j] - target[i * m->act + j];
            double d = 2.0 * err / (double)(n * m->act);
            loss += err * err;
            for (k = 0; k < m->obs; k++) {
                grad[j * in + k] += (float)(d * si[k]);
            }
            for (k = 0; k < m->goal; k++) {
                grad[j * in + m->obs + k] += (float)(d * gi[k]);
            }
            grad[m->act * in + j] += (float)d;
        }
    }
    loss /= (double)(n * m->act);
    if (!isfinite(loss)) {
        /* DIVERGED (ABI 1.1): the host reports the run as diverged; the instance stays usable. */
        free(grad);
        return lin_fail(error, AUGUR_STATUS_DIVERGED, "loss is %g; no update made", loss);
    }
    for (k = 0; k < m->n_params; k++) {
        m->velocity[k] = (float)(m->momentum * m->velocity[k] + grad[k]);
        m->params[k] -= (float)(m->lr * m->velocity[k]);
    }
    free(grad);
    if (metrics != NULL) {
        metrics->put(metrics->ctx, (AugurStr)AUGUR_STR_LIT("loss"), loss);
    }
    return AUGUR_STATUS_OK;
}

static AugurStatus lin_act(AugurInstance model, const AugurNamedTensor* fields, size_t count, AugurF32Mut actions_out,
                           const AugurWriter* error) {
    const float *s, *g;
    size_t n = 0, i;
    AugurStatus st;
    LIN_SELF(model, error);
    if ((st = lin_inputs(m, fields, count, &s, &g, &n, error)) != AUGUR_STATUS_OK) {
        return st;
    }
    if (actions_out.len != n * m->act || (actions_out.ptr == NULL && actions_out.len > 0)) {
        return lin_fail(error, AUGUR_STATUS_INVALID_ARGUMENT, "actions_out has room for %zu values, expected %zu",
                        actions_out.len, n * m->act);
    }
    for (i = 0; i < n; i++) {
        lin_forward(m, s + i * m->obs, g + i * m->goal, actions_out.ptr + i * m->act);
    }
    return AUGUR_STATUS_OK;
}

static AugurStatus lin_predict(AugurInstance model, const AugurNamedTensor* fields, size_t count,
                               const AugurTensorSink* out, const AugurWriter* error) {
    const float *s, *g;
    size_t n = 0, i;
    float* a;
    int64_t shape[2];
    AugurTensor t;
    AugurStatus st;
    LIN_SELF(model, error);
    if ((st = lin_inputs(m, fields, count, &s, &g, &n, error)) != AUGUR_STATUS_OK) {
        return st;
    }
    a = (float*)malloc((n * m->act + 1) * sizeof *a);
    if (a == NULL) {
        return lin_fail(error, AUGUR_STATUS_ERROR, "out of memory");
    }
    for (i = 0; i < n; i++) {
        lin_forward(m, s + i * m->obs, g + i * m->goal, a + i * m->act);
    }
    shape[0] = (int64_t)n;
    shape[1] = (int64_t)m->act;
    t.dtype = AUGUR_DTYPE_F32;
    t.ndim = 2;
    t.shape = shape;
    t.data = a;
    t.byte_len = n * m->act * sizeof *a;
    if (out != NULL) {
        out->put(out->ctx, (AugurStr)AUGUR_STR_LIT("action"), &t); /* the host copies */
    }
    free(a);
    return AUGUR_STATUS_OK;
}

/* The safetensors header of this model: one F32 tensor "params", padded to 8 bytes. */
static int lin_header(const Linear* m, char* buf, size_t cap) {
    int n = snprintf(buf, cap, "{\"params\":{\"dtype\":\"F32\",\"shape\":[%zu],\"data_offsets\":[0,%zu]}}", m->n_params,
                     m->n_params * 4);
    while (n > 0 && (size_t)n + 1 < cap && n % 8 != 0) {
        buf[n++] = ' ';
        buf[n] = '\0';
    }
    return n;
}

static AugurStatus lin_save(AugurInstance model, const AugurWriter* out, const AugurWriter* error) {
    char header[256];
    uint8_t len[8];
    uint8_t* data;
    size_t k;
    int n, b;
    LIN_SELF(model, error);
    n = lin_header(m, header, sizeof header);
    if (n <= 0 || (size_t)n >= sizeof header) {
        return lin_fail(error, AUGUR_STATUS_ERROR, "header does not fit its buffer");
    }
    for (b = 0; b < 8; b++) {
        len[b] = (uint8_t)(((uint64_t)n >> (8 * b)) & 0xFF);
    }
    data = (uint8_t*)malloc(m->n_params * 4);
    if (data == NULL) {
        return lin_fail(error, AUGUR_STATUS_ERROR, "out of memory");
    }
    for (k = 0; k < m->n_params; k++) {
        uint32_t bits;
        memcpy(&bits, &m->params[k], 4);
        for (b = 0; b < 4; b++) {
            data[4 * k + (size_t)b] = (uint8_t)((bits >> (8 * b)) & 0xFF); /* little-endian */
        }
    }
    augur_write(out, len, 8);
    augur_write(out, header, (size_t)n);
    augur_write(out, data, m->n_params * 4);
    free(data);
    return AUGUR_STATUS_OK;
}

/* Reads exactly `len` bytes from the host's reader. */
static int lin_read(const AugurReader* input, uint8_t* buf, size_t len) {
    size_t got = 0;
    while (got < len) {
        int64_t r = input->read(input->ctx, buf + got, len - got);
        if (r <= 0) {
            return 0;
        }
        got += (size_t)r;
    }
    return 1;
}

/* Reads the value after `"key":` at or after `from` as an unsigned integer list entry: returns
 * the position after `"key"`, or NULL. */
static const char* lin_after_key(const char* from, const char* key) {
    char pattern[64];
    const char* p;
    snprintf(pattern, sizeof pattern, "\"%s\"", key);
    p = strstr(from, pattern);
    return p == NULL ? NULL : p + strlen(pattern);
}

/* Loads "params" from a safetensors stream. The host hands back its checkpoint file's stream:
 * the bytes `save` wrote with augur's own entry added under "__metadata__", so the tensor is
 * found by name and by its data_offsets, never by comparing the header's bytes. */
static AugurStatus lin_load(AugurInstance model, const AugurReader* input, const AugurWriter* error) {
    uint8_t len[8];
    uint64_t n = 0;
    char* header;
    uint8_t* data;
    size_t cap = 0, got = 0, k;
    const char* p;
    char* end;
    unsigned long long shape, lo, hi;
    int b;
    AugurStatus st = AUGUR_STATUS_OK;
    LIN_SELF(model, error);
    if (input == NULL || !lin_read(input, len, 8)) {
        return lin_fail(error, AUGUR_STATUS_INVALID_ARGUMENT, "not a safetensors stream: too short");
    }
    for (b = 0; b < 8; b++) {
        n |= (uint64_t)len[b] << (8 * b);
    }
    if (n == 0 || n > (1u << 24)) {
        return lin_fail(error, AUGUR_STATUS_INVALID_ARGUMENT, "not a safetensors stream: header length %llu",
                        (unsigned long long)n);
    }
    header = (char*)malloc((size_t)n + 1);
    if (header == NULL) {
        return lin_fail(error, AUGUR_STATUS_ERROR, "out of memory");
    }
    if (!lin_read(input, (uint8_t*)header, (size_t)n)) {
        free(header);
        return lin_fail(error, AUGUR_STATUS_INVALID_ARGUMENT, "the safetensors header is truncated");
    }
    header[n] = '\0';
    /* "params": {"dtype": "F32", "shape": [N], "data_offsets": [lo, hi]}, its keys in any order. */
    shape = lo = hi = 0;
    p = lin_after_key(header, "params");
    if (p != NULL && (end = strchr(p, '}')) != NULL) {
        const char* sh;
        const char* off;
        *end = '\0'; /* the search stays inside the params entry */
        sh = lin_after_key(p, "shape");
        off = lin_after_key(p, "data_offsets");
        sh = sh ? strchr(sh, '[') : NULL;
        off = off ? strchr(off, '[') : NULL;
        if (sh != NULL && off != NULL && strstr(p, "\"F32\"") != NULL) {
            shape = strtoull(sh + 1, NULL, 10);
            lo = strtoull(off + 1, &end, 10);
            p = strchr(end, ',');
            hi = p ? strtoull(p + 1, NULL, 10) : 0;
        } else {
            p = NULL;
        }
    }
    free(header);
    if (p == NULL || shape != m->n_params || hi < lo || hi - lo != m->n_params * 4) {
        return lin_fail(error, AUGUR_STATUS_INVALID_ARGUMENT,
                        "the checkpoint is not this model's: it needs a tensor 'params' of %zu F32 values", m->n_params);
    }
    /* The data section: read all of it, then take [lo, hi). */
    data = NULL;
    for (;;) {
        int64_t r;
        if (got == cap) {
            uint8_t* bigger = (uint8_t*)realloc(data, cap ? 2 * cap : 4096);
            if (bigger == NULL) {
                free(data);
                return lin_fail(error, AUGUR_STATUS_ERROR, "out of memory");
            }
            data = bigger;
            cap = cap ? 2 * cap : 4096;
        }
        r = input->read(input->ctx, data + got, cap - got);
        if (r < 0) {
            st = lin_fail(error, AUGUR_STATUS_ERROR, "reading the checkpoint failed");
            break;
        }
        if (r == 0) {
            break;
        }
        got += (size_t)r;
    }
    if (st == AUGUR_STATUS_OK && hi > got) {
        st = lin_fail(error, AUGUR_STATUS_INVALID_ARGUMENT, "the data section holds %zu bytes, 'params' ends at %llu",
                      got, hi);
    }
    if (st == AUGUR_STATUS_OK) {
        for (k = 0; k < m->n_params; k++) {
            uint32_t bits = 0;
            for (b = 0; b < 4; b++) {
                bits |= (uint32_t)data[lo + 4 * k + (size_t)b] << (8 * b);
            }
            memcpy(&m->params[k], &bits, 4);
            m->velocity[k] = 0.0f;
        }
    }
    free(data);
    return st;
}

static const AugurModelVtable lin_vtable = {
    (uint32_t)sizeof(AugurModelVtable), lin_destroy, lin_describe, lin_train_step, lin_act, lin_predict, lin_save,
    lin_load,
};

/* ---- the factory and the entry point ------------------------------------------------------ */

static AugurStatus lin_create(const AugurModelFactory* factory, AugurStr config, AugurInstance* instance_out,
                              const AugurModelVtable** vtable_out, const AugurWriter* error) {
    char buf[65536];
    double dims[3], lr, momentum, seed;
    const char* keys[3] = {"observation_dim", "goal_dim", "action_dim"};
    Linear* m;
    uint64_t rng;
    size_t k;
    (void)factory;
    if (instance_out == NULL || vtable_out == NULL) {
        return lin_fail(error, AUGUR_STATUS_INVALID_ARGUMENT, "null out pointer");
    }
    if (config.len >= sizeof buf) {
        return lin_fail(error, AUGUR_STATUS_INVALID_ARGUMENT, "config is longer than %zu bytes", sizeof buf - 1);
    }
    memcpy(buf, config.ptr, config.len);
    buf[config.len] = '\0';
    for (k = 0; k < 3; k++) {
        if (!lin_json_number(buf, keys[k], -1.0, &dims[k]) || dims[k] < 1 || dims[k] > LIN_MAX_DIM ||
            dims[k] != floor(dims[k])) {
            return lin_fail(error, AUGUR_STATUS_INVALID_ARGUMENT, "config needs an integer '%s' in 1..%u", keys[k],
                            LIN_MAX_DIM);
        }
    }
    if (!lin_json_number(buf, "lr", 0.05, &lr) || !(lr > 0) || !lin_json_number(buf, "momentum", 0.9, &momentum) ||
        !(momentum >= 0 && momentum < 1) || !lin_json_number(buf, "seed", 0.0, &seed) || seed < 0) {
        return lin_fail(error, AUGUR_STATUS_INVALID_ARGUMENT,
                        "config: lr must be > 0, momentum in [0, 1), seed a non-negative integer");
    }
    m = (Linear*)calloc(1, sizeof *m);
    if (m == NULL) {
        return lin_fail(error, AUGUR_STATUS_ERROR, "out of memory");
    }
    m->obs = (size_t)dims[0];
    m->goal = (size_t)dims[1];
    m->act = (size_t)dims[2];
    m->lr = lr;
    m->momentum = momentum;
    m->n_params = m->act * (m->obs + m->goal) + m->act;
    m->params = (float*)calloc(m->n_params, sizeof *m->params);
    m->velocity = (float*)calloc(m->n_params, sizeof *m->velocity);
    if (m->params == NULL || m->velocity == NULL) {
        lin_destroy(m);
        return lin_fail(error, AUGUR_STATUS_ERROR, "out of memory");
    }
    rng = (uint64_t)seed;
    for (k = 0; k < m->act * (m->obs + m->goal); k++) {
        m->params[k] = lin_init(&rng); /* biases start at 0 */
    }
    *instance_out = m;
    *vtable_out = &lin_vtable;
    return AUGUR_STATUS_OK;
}

static const AugurModelFactory lin_model_factories[1] = {{
    (uint32_t)sizeof(AugurModelFactory),
    AUGUR_STR_LIT(LIN_ID),
    AUGUR_STR_LIT(LIN_VERSION),
    AUGUR_STR_LIT("goal-conditioned linear policy a = W[s; g] + b, SGD with momentum (example C model plugin)"),
    NULL,
    lin_create,
}};

static const AugurPluginDescriptor lin_descriptor = {
    AUGUR_ABI_MAJOR,
    AUGUR_ABI_MINOR,
    (uint32_t)sizeof(AugurPluginDescriptor),
    AUGUR_STR_LIT("c-linear-policy"),
    AUGUR_STR_LIT(LIN_VERSION),
    NULL,
    0,
    lin_model_factories,
    sizeof lin_model_factories / sizeof lin_model_factories[0],
};

AUGUR_EXPORT const AugurPluginDescriptor* augur_plugin_entry(void) {
    return &lin_descriptor;
}
