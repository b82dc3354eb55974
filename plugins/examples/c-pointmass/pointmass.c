/*
 * c-pointmass: an example augur env plugin in plain C (libc + libm only).
 *
 * A point mass in the arena [-1, 1]^2 has to reach a goal.
 *   state        (x, y, vx, vy), goal (gx, gy), step count, RNG state
 *   observation  (x, y, vx, vy), dim 4
 *   action       (ax, ay) in [-1, 1]^2 (checked for size and finiteness, then clipped)
 *   dynamics     semi-implicit Euler with damping, dt = 0.1 s:
 *                  v <- 0.9 * v + 1.0 * a * dt     (terminal speed 1 unit/s at |a| = 1)
 *                  p <- p + v * dt
 *                then p is clamped to the arena; touching a wall zeroes that velocity component
 *   reward       1 and terminated when |p - g| <= 0.1 after the step, else 0
 *   truncated    when step 100 ends without reaching the goal
 *   reset(seed)  seeds a splitmix64 generator from seed and samples the start (at rest) and a
 *                goal more than 0.2 away, uniformly in the arena; options are a JSON object (or
 *                empty): {"goal": [gx, gy]} sets the goal, as every env must (the host passes
 *                the rollout goal this way); other keys are ignored
 *   demonstrator (ABI 1.1) a noisy PD controller toward the goal, for `augur collect`
 *
 * Build:
 *   cc -std=c99 -Wall -Wextra -pedantic -shared -fPIC -I plugins/sdk/include \
 *      plugins/examples/c-pointmass/pointmass.c -o libaugur_c_pointmass.so -lm
 */
#include "augur_plugin.h"

#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#define PM_ID "c-pointmass-v0"
#define PM_PLUGIN_NAME "c-pointmass"
#define PM_VERSION "0.1.0"

#define PM_OBS_DIM 4u
#define PM_ACT_DIM 2u
#define PM_GOAL_DIM 2u
#define PM_MAX_STEPS 100u
#define PM_DT 0.1
#define PM_DAMPING 0.9
#define PM_ACCEL 1.0 /* velocity gained per second at full action */
#define PM_THRESHOLD 0.1
#define PM_MIN_START_GOAL_DISTANCE (2.0 * PM_THRESHOLD)

/* get_state bytes: magic, steps, x, y, vx, vy, gx, gy, rng; all little-endian. */
#define PM_STATE_MAGIC 0x314D5043u /* "CPM1" */
#define PM_STATE_LEN (4u + 4u + 6u * 8u + 8u)

/* render_text never draws more than this many rows or columns. */
#define PM_RENDER_MAX 1024u

typedef struct PointMass {
    double x, y, vx, vy;
    double gx, gy;
    uint32_t steps;
    uint64_t rng;
} PointMass;

/* ---- small helpers ------------------------------------------------------------------------ */

#if defined(__GNUC__) || defined(__clang__)
#define PM_PRINTF(f, a) __attribute__((format(printf, f, a)))
#else
#define PM_PRINTF(f, a)
#endif

/* Writes a formatted message to the error writer and returns status. */
static AugurStatus pm_fail(const AugurWriter* error, AugurStatus status, const char* fmt, ...) PM_PRINTF(3, 4);

static AugurStatus pm_fail(const AugurWriter* error, AugurStatus status, const char* fmt, ...) {
    char msg[256];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(msg, sizeof msg, fmt, ap);
    va_end(ap);
    augur_write_str(error, msg);
    return status;
}

/* Formats a JSON number (or null for NaN/infinity), independent of the C locale. */
static void pm_json_number(double v, char* buf, size_t cap) {
    size_t i;
    if (!isfinite(v)) {
        snprintf(buf, cap, "null");
        return;
    }
    snprintf(buf, cap, "%.9g", v);
    for (i = 0; buf[i] != '\0'; i++) {
        if (buf[i] == ',') {
            buf[i] = '.';
        }
    }
}

/* splitmix64: tiny, fast, and its whole state is one integer (easy to save). */
static uint64_t pm_next_u64(uint64_t* state) {
    uint64_t z = (*state += UINT64_C(0x9E3779B97F4A7C15));
    z = (z ^ (z >> 30)) * UINT64_C(0xBF58476D1CE4E5B9);
    z = (z ^ (z >> 27)) * UINT64_C(0x94D049BB133111EB);
    return z ^ (z >> 31);
}

/* Uniform in [-1, 1). */
static double pm_uniform(uint64_t* state) {
    double u = (double)(pm_next_u64(state) >> 11) * (1.0 / 9007199254740992.0);
    return 2.0 * u - 1.0;
}

static double pm_clamp(double v, double lo, double hi) {
    return v < lo ? lo : (v > hi ? hi : v);
}

static int pm_in_arena(double v) {
    return v >= -1.0 && v <= 1.0; /* false for NaN */
}

static double pm_distance(const PointMass* pm) {
    double dx = pm->x - pm->gx, dy = pm->y - pm->gy;
    return sqrt(dx * dx + dy * dy);
}

static void pm_observe(const PointMass* pm, float* obs) {
    obs[0] = (float)pm->x;
    obs[1] = (float)pm->y;
    obs[2] = (float)pm->vx;
    obs[3] = (float)pm->vy;
}

/* Checks a borrowed vector's length, pointer and values. */
static AugurStatus pm_check_view(const char* what, AugurF32View v, size_t want, const AugurWriter* error) {
    size_t i;
    if (v.len != want) {
        return pm_fail(error, AUGUR_STATUS_INVALID_ARGUMENT, "%s has %zu values, expected %zu", what, v.len, want);
    }
    if (v.ptr == NULL && v.len > 0) {
        return pm_fail(error, AUGUR_STATUS_INVALID_ARGUMENT, "%s is a null pointer", what);
    }
    for (i = 0; i < v.len; i++) {
        if (!isfinite(v.ptr[i])) {
            return pm_fail(error, AUGUR_STATUS_INVALID_ARGUMENT, "%s[%zu] is %g, not a finite number", what, i, (double)v.ptr[i]);
        }
    }
    return AUGUR_STATUS_OK;
}

/* Checks a host-owned output buffer's length and pointer. */
static AugurStatus pm_check_out(const char* what, AugurF32Mut v, size_t want, const AugurWriter* error) {
    if (v.len != want) {
        return pm_fail(error, AUGUR_STATUS_INVALID_ARGUMENT, "%s has room for %zu values, expected %zu", what, v.len, want);
    }
    if (v.ptr == NULL && v.len > 0) {
        return pm_fail(error, AUGUR_STATUS_INVALID_ARGUMENT, "%s is a null pointer", what);
    }
    return AUGUR_STATUS_OK;
}

/* Checks that a JSON argument is empty (whitespace only) or looks like an object. */
static AugurStatus pm_check_json_object(const char* what, AugurStr s, const AugurWriter* error) {
    size_t i = 0;
    if (s.ptr == NULL) {
        return s.len == 0 ? AUGUR_STATUS_OK : pm_fail(error, AUGUR_STATUS_INVALID_ARGUMENT, "%s is a null pointer", what);
    }
    while (i < s.len && (s.ptr[i] == ' ' || s.ptr[i] == '\t' || s.ptr[i] == '\n' || s.ptr[i] == '\r')) {
        i++;
    }
    if (i < s.len && s.ptr[i] != '{') {
        return pm_fail(error, AUGUR_STATUS_INVALID_ARGUMENT, "%s must be a JSON object (or empty)", what);
    }
    return AUGUR_STATUS_OK;
}

static void pm_write_info(const PointMass* pm, const AugurWriter* info) {
    char buf[128], dist[32];
    double d = pm_distance(pm);
    pm_json_number(d, dist, sizeof dist);
    snprintf(buf, sizeof buf, "{\"distance\":%s,\"success\":%s,\"steps\":%u}", dist,
             d <= PM_THRESHOLD ? "true" : "false", (unsigned)pm->steps);
    augur_write_str(info, buf);
}

static void pm_reset_state(PointMass* pm, uint64_t seed) {
    int tries;
    pm->rng = seed;
    pm->x = pm_uniform(&pm->rng);
    pm->y = pm_uniform(&pm->rng);
    pm->vx = 0.0;
    pm->vy = 0.0;
    /* Resample the goal until it is not (almost) reached already; the loop is deterministic. */
    for (tries = 0; tries < 1000; tries++) {
        pm->gx = pm_uniform(&pm->rng);
        pm->gy = pm_uniform(&pm->rng);
        if (pm_distance(pm) > PM_MIN_START_GOAL_DISTANCE) {
            break;
        }
    }
    pm->steps = 0;
}

/* Advances one instance; the action must already be checked (2 finite values). */
static void pm_advance(PointMass* pm, const float* action, float* obs, AugurStepResult* result) {
    double ax = pm_clamp((double)action[0], -1.0, 1.0);
    double ay = pm_clamp((double)action[1], -1.0, 1.0);
    int success;

    pm->vx = PM_DAMPING * pm->vx + PM_ACCEL * ax * PM_DT;
    pm->vy = PM_DAMPING * pm->vy + PM_ACCEL * ay * PM_DT;
    pm->x += pm->vx * PM_DT;
    pm->y += pm->vy * PM_DT;
    if (pm->x < -1.0 || pm->x > 1.0) {
        pm->x = pm_clamp(pm->x, -1.0, 1.0);
        pm->vx = 0.0;
    }
    if (pm->y < -1.0 || pm->y > 1.0) {
        pm->y = pm_clamp(pm->y, -1.0, 1.0);
        pm->vy = 0.0;
    }
    if (pm->steps < UINT32_MAX) {
        pm->steps++;
    }

    success = pm_distance(pm) <= PM_THRESHOLD;
    result->reward = success ? 1.0 : 0.0;
    result->terminated = (uint8_t)(success ? 1 : 0);
    result->truncated = (uint8_t)(!success && pm->steps >= PM_MAX_STEPS ? 1 : 0);
    pm_observe(pm, obs);
}

/* ---- state bytes -------------------------------------------------------------------------- */

static void pm_put_u32(uint8_t* p, uint32_t v) {
    int i;
    for (i = 0; i < 4; i++) {
        p[i] = (uint8_t)(v >> (8 * i));
    }
}

static void pm_put_u64(uint8_t* p, uint64_t v) {
    int i;
    for (i = 0; i < 8; i++) {
        p[i] = (uint8_t)(v >> (8 * i));
    }
}

static void pm_put_f64(uint8_t* p, double v) {
    uint64_t bits;
    memcpy(&bits, &v, sizeof bits);
    pm_put_u64(p, bits);
}

static uint32_t pm_get_u32(const uint8_t* p) {
    uint32_t v = 0;
    int i;
    for (i = 0; i < 4; i++) {
        v |= (uint32_t)p[i] << (8 * i);
    }
    return v;
}

static uint64_t pm_get_u64(const uint8_t* p) {
    uint64_t v = 0;
    int i;
    for (i = 0; i < 8; i++) {
        v |= (uint64_t)p[i] << (8 * i);
    }
    return v;
}

static double pm_get_f64(const uint8_t* p) {
    uint64_t bits = pm_get_u64(p);
    double v;
    memcpy(&v, &bits, sizeof v);
    return v;
}

/* ---- the vtable --------------------------------------------------------------------------- */

#define PM_SELF(env, error)                                                                      \
    PointMass* pm = (PointMass*)(env);                                                           \
    if (pm == NULL) {                                                                            \
        return pm_fail((error), AUGUR_STATUS_INVALID_ARGUMENT, "null instance");                 \
    }

static void pm_destroy(AugurInstance env) {
    free(env);
}

static AugurStatus pm_spec(AugurInstance env, const AugurWriter* out, const AugurWriter* error) {
    char buf[1024], dt[32], threshold[32];
    int n;
    PM_SELF(env, error)
    (void)pm;
    pm_json_number(PM_DT, dt, sizeof dt);
    pm_json_number(PM_THRESHOLD, threshold, sizeof threshold);
    n = snprintf(buf, sizeof buf,
                 "{\"id\":\"%s\","
                 "\"observation\":{\"dim\":%u,\"low\":[-1,-1,null,null],\"high\":[1,1,null,null]},"
                 "\"action\":{\"dim\":%u,\"low\":[-1,-1],\"high\":[1,1]},"
                 "\"goal\":{\"dim\":%u,\"low\":[-1,-1],\"high\":[1,1]},"
                 "\"max_steps\":%u,\"dt\":%s,"
                 "\"success\":{\"kind\":\"goal_distance\",\"threshold\":%s,\"score\":\"success rate x 100\"},"
                 "\"position_indices\":[0,1],\"state\":true,\"render_text\":true}",
                 PM_ID, PM_OBS_DIM, PM_ACT_DIM, PM_GOAL_DIM, PM_MAX_STEPS, dt, threshold);
    if (n < 0 || (size_t)n >= sizeof buf) {
        return pm_fail(error, AUGUR_STATUS_ERROR, "spec JSON does not fit its buffer");
    }
    augur_write(out, buf, (size_t)n);
    return AUGUR_STATUS_OK;
}

/* Skips JSON whitespace. */
static const char* pm_skip_ws(const char* p) {
    while (*p == ' ' || *p == '\t' || *p == '\n' || *p == '\r') {
        p++;
    }
    return p;
}

/* Reads options' "goal": [gx, gy] into gx, gy. Returns OK and sets *found (0 when absent), or
 * INVALID_ARGUMENT with a message. A small reader for this one key, not a JSON parser: the
 * options were already checked to be one JSON object. */
static AugurStatus pm_goal_option(AugurStr options, int* found, double* gx, double* gy, const AugurWriter* error) {
    char buf[4096];
    const char* p;
    char* end;
    double v[2];
    int i;
    *found = 0;
    if (options.len == 0) {
        return AUGUR_STATUS_OK;
    }
    if (options.len >= sizeof buf) {
        return pm_fail(error, AUGUR_STATUS_INVALID_ARGUMENT, "options are longer than %u bytes", (unsigned)sizeof buf - 1);
    }
    memcpy(buf, options.ptr, options.len);
    buf[options.len] = '\0';
    p = strstr(buf, "\"goal\"");
    if (p == NULL) {
        return AUGUR_STATUS_OK;
    }
    p = pm_skip_ws(p + 6);
    if (*p != ':') {
        return pm_fail(error, AUGUR_STATUS_INVALID_ARGUMENT, "option 'goal' must be [x, y]");
    }
    p = pm_skip_ws(p + 1);
    if (*p != '[') {
        return pm_fail(error, AUGUR_STATUS_INVALID_ARGUMENT, "option 'goal' must be [x, y]");
    }
    p++;
    for (i = 0; i < 2; i++) {
        p = pm_skip_ws(p);
        v[i] = strtod(p, &end);
        if (end == p || !isfinite(v[i]) || !pm_in_arena(v[i])) {
            return pm_fail(error, AUGUR_STATUS_INVALID_ARGUMENT, "option 'goal' must be [x, y] inside the arena [-1, 1]");
        }
        p = pm_skip_ws(end);
        if (*p != (i == 0 ? ',' : ']')) {
            return pm_fail(error, AUGUR_STATUS_INVALID_ARGUMENT, "option 'goal' must be [x, y]");
        }
        p++;
    }
    *found = 1;
    *gx = v[0];
    *gy = v[1];
    return AUGUR_STATUS_OK;
}

static AugurStatus pm_reset(AugurInstance env, uint64_t seed, AugurStr options, AugurF32Mut obs_out,
                            const AugurWriter* info, const AugurWriter* error) {
    AugurStatus st;
    int has_goal;
    double gx, gy;
    PM_SELF(env, error)
    if ((st = pm_check_out("observation buffer", obs_out, PM_OBS_DIM, error)) != AUGUR_STATUS_OK ||
        (st = pm_check_json_object("options", options, error)) != AUGUR_STATUS_OK ||
        (st = pm_goal_option(options, &has_goal, &gx, &gy, error)) != AUGUR_STATUS_OK) {
        return st;
    }
    pm_reset_state(pm, seed);
    if (has_goal) {
        pm->gx = gx;
        pm->gy = gy;
    }
    pm_observe(pm, obs_out.ptr);
    pm_write_info(pm, info);
    return AUGUR_STATUS_OK;
}

static AugurStatus pm_step(AugurInstance env, AugurF32View action, AugurF32Mut obs_out,
                           AugurStepResult* result, const AugurWriter* info, const AugurWriter* error) {
    AugurStatus st;
    PM_SELF(env, error)
    if ((st = pm_check_view("action", action, PM_ACT_DIM, error)) != AUGUR_STATUS_OK ||
        (st = pm_check_out("observation buffer", obs_out, PM_OBS_DIM, error)) != AUGUR_STATUS_OK) {
        return st;
    }
    if (result == NULL) {
        return pm_fail(error, AUGUR_STATUS_INVALID_ARGUMENT, "null result pointer");
    }
    pm_advance(pm, action.ptr, obs_out.ptr, result);
    pm_write_info(pm, info);
    return AUGUR_STATUS_OK;
}

static AugurStatus pm_step_batch(const AugurInstance* envs, size_t count, AugurF32View actions,
                                 AugurF32Mut obs_out, AugurStepResult* results, const AugurWriter* error) {
    size_t i;
    AugurStatus st;
    if (count == 0) {
        return AUGUR_STATUS_OK;
    }
    if (envs == NULL || results == NULL) {
        return pm_fail(error, AUGUR_STATUS_INVALID_ARGUMENT, "null instance or result array");
    }
    if (count > (size_t)-1 / PM_OBS_DIM) {
        return pm_fail(error, AUGUR_STATUS_INVALID_ARGUMENT, "batch of %zu is too large", count);
    }
    /* Check everything first, so that an error leaves no instance half-stepped. */
    if ((st = pm_check_view("actions", actions, count * PM_ACT_DIM, error)) != AUGUR_STATUS_OK ||
        (st = pm_check_out("observation buffer", obs_out, count * PM_OBS_DIM, error)) != AUGUR_STATUS_OK) {
        return st;
    }
    for (i = 0; i < count; i++) {
        if (envs[i] == NULL) {
            return pm_fail(error, AUGUR_STATUS_INVALID_ARGUMENT, "instance %zu is null", i);
        }
    }
    for (i = 0; i < count; i++) {
        pm_advance((PointMass*)envs[i], actions.ptr + i * PM_ACT_DIM, obs_out.ptr + i * PM_OBS_DIM, &results[i]);
    }
    return AUGUR_STATUS_OK;
}

static AugurStatus pm_set_goal(AugurInstance env, AugurF32View goal, const AugurWriter* error) {
    AugurStatus st;
    size_t i;
    PM_SELF(env, error)
    if ((st = pm_check_view("goal", goal, PM_GOAL_DIM, error)) != AUGUR_STATUS_OK) {
        return st;
    }
    for (i = 0; i < PM_GOAL_DIM; i++) {
        if (!pm_in_arena((double)goal.ptr[i])) {
            return pm_fail(error, AUGUR_STATUS_INVALID_ARGUMENT, "goal[%zu] = %g is outside the arena [-1, 1]", i, (double)goal.ptr[i]);
        }
    }
    pm->gx = (double)goal.ptr[0];
    pm->gy = (double)goal.ptr[1];
    return AUGUR_STATUS_OK;
}

static AugurStatus pm_get_goal(AugurInstance env, AugurF32Mut goal_out, const AugurWriter* error) {
    AugurStatus st;
    PM_SELF(env, error)
    if ((st = pm_check_out("goal buffer", goal_out, PM_GOAL_DIM, error)) != AUGUR_STATUS_OK) {
        return st;
    }
    goal_out.ptr[0] = (float)pm->gx;
    goal_out.ptr[1] = (float)pm->gy;
    return AUGUR_STATUS_OK;
}

static AugurStatus pm_get_state(AugurInstance env, const AugurWriter* out, const AugurWriter* error) {
    uint8_t buf[PM_STATE_LEN];
    PM_SELF(env, error)
    pm_put_u32(buf + 0, PM_STATE_MAGIC);
    pm_put_u32(buf + 4, pm->steps);
    pm_put_f64(buf + 8, pm->x);
    pm_put_f64(buf + 16, pm->y);
    pm_put_f64(buf + 24, pm->vx);
    pm_put_f64(buf + 32, pm->vy);
    pm_put_f64(buf + 40, pm->gx);
    pm_put_f64(buf + 48, pm->gy);
    pm_put_u64(buf + 56, pm->rng);
    augur_write(out, buf, sizeof buf);
    return AUGUR_STATUS_OK;
}

static AugurStatus pm_set_state(AugurInstance env, AugurBytes state, const AugurWriter* error) {
    PointMass s;
    const uint8_t* p = state.ptr;
    PM_SELF(env, error)
    if (state.len != PM_STATE_LEN) {
        return pm_fail(error, AUGUR_STATUS_INVALID_ARGUMENT, "state has %zu bytes, expected %u (from get_state of " PM_ID ")", state.len, PM_STATE_LEN);
    }
    if (p == NULL) {
        return pm_fail(error, AUGUR_STATUS_INVALID_ARGUMENT, "state is a null pointer");
    }
    if (pm_get_u32(p) != PM_STATE_MAGIC) {
        return pm_fail(error, AUGUR_STATUS_INVALID_ARGUMENT, "state bytes are not from get_state of " PM_ID " (bad magic)");
    }
    s.steps = pm_get_u32(p + 4);
    s.x = pm_get_f64(p + 8);
    s.y = pm_get_f64(p + 16);
    s.vx = pm_get_f64(p + 24);
    s.vy = pm_get_f64(p + 32);
    s.gx = pm_get_f64(p + 40);
    s.gy = pm_get_f64(p + 48);
    s.rng = pm_get_u64(p + 56);
    if (!pm_in_arena(s.x) || !pm_in_arena(s.y) || !pm_in_arena(s.gx) || !pm_in_arena(s.gy) ||
        !isfinite(s.vx) || !isfinite(s.vy)) {
        return pm_fail(error, AUGUR_STATUS_INVALID_ARGUMENT, "state holds a position, goal or velocity outside the arena or not finite");
    }
    *pm = s;
    return AUGUR_STATUS_OK;
}

/* Maps a world point to a cell of a w x h grid (row 0 at the top, y = 1); 0 if off the arena. */
static int pm_cell(double x, double y, uint32_t w, uint32_t h, uint32_t* col, uint32_t* row) {
    double fx, fy;
    if (!pm_in_arena(x) || !pm_in_arena(y) || w == 0 || h == 0) {
        return 0;
    }
    fx = (x + 1.0) * 0.5 * (double)w;
    fy = (1.0 - y) * 0.5 * (double)h;
    *col = fx >= (double)w ? w - 1 : (uint32_t)fx;
    *row = fy >= (double)h ? h - 1 : (uint32_t)fy;
    return 1;
}

static AugurStatus pm_render_text(AugurInstance env, uint32_t cols, uint32_t rows,
                                  const AugurOverlayPoint* overlay, size_t overlay_len,
                                  const AugurWriter* out, const AugurWriter* error) {
    /* Draw order, later on top: predicted '.', trail '*', overlay goal 'g', goal 'G', agent '@',
     * cursor '+'. Unknown overlay kinds (from newer hosts) are skipped. */
    static const AugurOverlayKind below[3] = {AUGUR_OVERLAY_PREDICTED, AUGUR_OVERLAY_TRAIL, AUGUR_OVERLAY_GOAL};
    static const char below_glyph[3] = {'.', '*', 'g'};
    char* grid;
    size_t stride, len, i, k;
    uint32_t r, c, w, h, off, col, row;
    int border;
    PM_SELF(env, error)

    if (overlay == NULL && overlay_len > 0) {
        return pm_fail(error, AUGUR_STATUS_INVALID_ARGUMENT, "overlay is a null pointer");
    }
    if (cols > PM_RENDER_MAX) {
        cols = PM_RENDER_MAX;
    }
    if (rows > PM_RENDER_MAX) {
        rows = PM_RENDER_MAX;
    }
    if (cols == 0 || rows == 0) {
        return AUGUR_STATUS_OK; /* an empty picture */
    }
    stride = (size_t)cols + 1; /* each line plus its '\n' */
    grid = (char*)malloc(stride * rows);
    if (grid == NULL) {
        return pm_fail(error, AUGUR_STATUS_ERROR, "out of memory rendering %ux%u", (unsigned)cols, (unsigned)rows);
    }

    /* A border when there is room for one, else the whole grid is the arena. */
    border = cols >= 3 && rows >= 3;
    off = border ? 1u : 0u;
    w = cols - 2 * off;
    h = rows - 2 * off;
    for (r = 0; r < rows; r++) {
        char* line = grid + (size_t)r * stride;
        for (c = 0; c < cols; c++) {
            int top_or_bottom = border && (r == 0 || r == rows - 1);
            int side = border && (c == 0 || c == cols - 1);
            line[c] = top_or_bottom ? (side ? '+' : '-') : (side ? '|' : ' ');
        }
        line[cols] = '\n';
    }

#define PM_PUT(px, py, glyph)                                                                    \
    do {                                                                                         \
        if (pm_cell((px), (py), w, h, &col, &row)) {                                             \
            grid[(size_t)(row + off) * stride + col + off] = (glyph);                            \
        }                                                                                        \
    } while (0)

    for (k = 0; k < 3; k++) {
        for (i = 0; i < overlay_len; i++) {
            if (overlay[i].kind == below[k]) {
                PM_PUT((double)overlay[i].x, (double)overlay[i].y, below_glyph[k]);
            }
        }
    }
    PM_PUT(pm->gx, pm->gy, 'G');
    PM_PUT(pm->x, pm->y, '@');
    for (i = 0; i < overlay_len; i++) {
        if (overlay[i].kind == AUGUR_OVERLAY_CURSOR) {
            PM_PUT((double)overlay[i].x, (double)overlay[i].y, '+');
        }
    }
#undef PM_PUT

    len = stride * rows - 1; /* no '\n' after the last line */
    augur_write(out, grid, len);
    free(grid);
    return AUGUR_STATUS_OK;
}

static const AugurEnvVtable pm_vtable = {
    (uint32_t)sizeof(AugurEnvVtable),
    pm_destroy,
    pm_spec,
    pm_reset,
    pm_step,
    pm_step_batch,
    pm_set_goal,
    pm_get_goal,
    pm_get_state,
    pm_set_state,
    pm_render_text,
};

/* ---- the demonstrator (ABI 1.1): scripted data for `augur collect c-pointmass-v0` --------- */

/* A PD controller toward the goal, a = clip(PM_DEMO_KP * (g - p) - PM_DEMO_KD * v + noise), with
 * N(0, sigma^2) noise per axis from its own splitmix64 stream seeded by the collection's seed.
 * Variants: "expert" (sigma 0.1) and "noisy" (sigma 0.5). The host runs the loop, the env and
 * the file; this only picks actions. No reset options: each episode's start and goal come from
 * the env's own reset. */
#define PM_DEMO_KP 4.0
#define PM_DEMO_KD 1.0
#define PM_DEMO_EPISODES 200u

typedef struct PointMassDemo {
    double gx, gy;
    double sigma;
    int noisy;
    uint64_t rng;
} PointMassDemo;

/* A standard normal draw (Box-Muller). */
static double pm_normal(uint64_t* state) {
    double u1 = pm_uniform(state), u2 = pm_uniform(state);
    if (u1 < 1e-300) {
        u1 = 1e-300;
    }
    return sqrt(-2.0 * log(u1)) * cos(6.283185307179586 * u2);
}

/* Finds `"key"` in a NUL-terminated JSON object and returns the first byte of its value, or NULL.
 * The host's create config is {"seed": n, "spec": {...}, "variant": "..."}; neither key occurs in a spec. */
static const char* pm_json_value(const char* json, const char* key) {
    char pattern[64];
    const char* p;
    snprintf(pattern, sizeof pattern, "\"%s\"", key);
    p = strstr(json, pattern);
    if (p == NULL) {
        return NULL;
    }
    p = pm_skip_ws(p + strlen(pattern));
    return *p == ':' ? pm_skip_ws(p + 1) : NULL;
}

#define PM_DEMO_SELF(demo, error)                                                                \
    PointMassDemo* d = (PointMassDemo*)(demo);                                                   \
    if (d == NULL) {                                                                             \
        return pm_fail((error), AUGUR_STATUS_INVALID_ARGUMENT, "null demonstrator instance");   \
    }

static void pm_demo_destroy(AugurInstance demo) {
    free(demo);
}

static AugurStatus pm_demo_describe(AugurInstance demo, const AugurWriter* out, const AugurWriter* error) {
    char buf[1024];
    int n;
    PM_DEMO_SELF(demo, error);
    n = snprintf(buf, sizeof buf,
                 "{\"variant\":\"%s\",\"description\":\"PD controller toward the goal (kp %g, kd %g), action noise N(0, %g^2)\","
                 "\"kinds\":[\"reach\"],\"reset_options\":[],\"extra_infos\":[],\"default_episodes\":%u,"
                 "\"default_obs_noise\":0,\"relabel\":null,\"continue_after_terminal\":false}",
                 d->noisy ? "noisy" : "expert", PM_DEMO_KP, PM_DEMO_KD, d->sigma, PM_DEMO_EPISODES);
    if (n < 0 || (size_t)n >= sizeof buf) {
        return pm_fail(error, AUGUR_STATUS_ERROR, "info JSON does not fit its buffer");
    }
    augur_write(out, buf, (size_t)n);
    return AUGUR_STATUS_OK;
}

static AugurStatus pm_demo_plan(AugurInstance demo, uint64_t index, uint64_t planned, const AugurWriter* out,
                                const AugurWriter* error) {
    PM_DEMO_SELF(demo, error);
    (void)d;
    (void)index;
    (void)planned;
    augur_write_str(out, "{\"kind\":0,\"options\":[]}");
    return AUGUR_STATUS_OK;
}

static AugurStatus pm_demo_begin(AugurInstance demo, AugurF32View obs, AugurF32View goal, AugurStr info,
                                 const AugurWriter* error) {
    AugurStatus st;
    PM_DEMO_SELF(demo, error);
    (void)info;
    if ((st = pm_check_view("observation", obs, PM_OBS_DIM, error)) != AUGUR_STATUS_OK ||
        (st = pm_check_view("goal", goal, PM_GOAL_DIM, error)) != AUGUR_STATUS_OK) {
        return st;
    }
    d->gx = goal.ptr[0];
    d->gy = goal.ptr[1];
    return AUGUR_STATUS_OK;
}

static AugurStatus pm_demo_act(AugurInstance demo, AugurF32View obs, AugurF32View clean_obs, uint64_t step,
                               AugurF32Mut action_out, AugurF32Mut extras_out, const AugurWriter* error) {
    AugurStatus st;
    double a[2];
    size_t i;
    PM_DEMO_SELF(demo, error);
    (void)clean_obs;
    (void)step;
    if ((st = pm_check_view("observation", obs, PM_OBS_DIM, error)) != AUGUR_STATUS_OK ||
        (st = pm_check_out("action buffer", action_out, PM_ACT_DIM, error)) != AUGUR_STATUS_OK ||
        (st = pm_check_out("extras buffer", extras_out, 0, error)) != AUGUR_STATUS_OK) {
        return st;
    }
    a[0] = PM_DEMO_KP * (d->gx - obs.ptr[0]) - PM_DEMO_KD * obs.ptr[2];
    a[1] = PM_DEMO_KP * (d->gy - obs.ptr[1]) - PM_DEMO_KD * obs.ptr[3];
    for (i = 0; i < 2; i++) {
        action_out.ptr[i] = (float)pm_clamp(a[i] + d->sigma * pm_normal(&d->rng), -1.0, 1.0);
    }
    return AUGUR_STATUS_OK;
}

static AugurStatus pm_demo_observe(AugurInstance demo, AugurF32View next_obs, uint8_t ended, AugurF32Mut goal_out,
                                   uint32_t* flags_out, const AugurWriter* error) {
    PM_DEMO_SELF(demo, error);
    (void)d;
    (void)next_obs;
    (void)ended;
    (void)goal_out;
    if (flags_out == NULL) {
        return pm_fail(error, AUGUR_STATUS_INVALID_ARGUMENT, "null flags pointer");
    }
    *flags_out = 0; /* never retargets, never ends an episode early */
    return AUGUR_STATUS_OK;
}

static AugurStatus pm_demo_end_episode(AugurInstance demo, int32_t* success_out, const AugurWriter* error) {
    PM_DEMO_SELF(demo, error);
    (void)d;
    if (success_out == NULL) {
        return pm_fail(error, AUGUR_STATUS_INVALID_ARGUMENT, "null success pointer");
    }
    *success_out = -1; /* the host's rule: some step had reward > 0 */
    return AUGUR_STATUS_OK;
}

/* The vtable size this plugin declares: its header's struct (tests/fixtures/pointmass_abi_1_1.c
 * declares the ABI 1.1 size, before `relabel`, to check that 1.1 plugins still load). */
#ifndef PM_DEMO_VTABLE_SIZE
#define PM_DEMO_VTABLE_SIZE sizeof(AugurDemonstratorVtable)
#endif

static const AugurDemonstratorVtable pm_demo_vtable = {
    (uint32_t)PM_DEMO_VTABLE_SIZE,
    pm_demo_destroy,
    pm_demo_describe,
    pm_demo_plan,
    pm_demo_begin,
    pm_demo_act,
    pm_demo_observe,
    pm_demo_end_episode,
    NULL, /* relabel (ABI 1.2): this demonstrator has no relabel_source */
};

static AugurStatus pm_demo_create(const AugurDemonstratorFactory* factory, const AugurEnvFactory* env_factory,
                                  AugurStr config, AugurInstance* instance_out,
                                  const AugurDemonstratorVtable** vtable_out, const AugurWriter* error) {
    char buf[8192];
    const char* v;
    char* end;
    PointMassDemo* d;
    int noisy;
    unsigned long long seed;
    (void)factory;
    (void)env_factory;
    if (instance_out == NULL || vtable_out == NULL) {
        return pm_fail(error, AUGUR_STATUS_INVALID_ARGUMENT, "null out pointer");
    }
    if (config.len >= sizeof buf) {
        return pm_fail(error, AUGUR_STATUS_INVALID_ARGUMENT, "config is longer than %u bytes", (unsigned)sizeof buf - 1);
    }
    memcpy(buf, config.ptr, config.len);
    buf[config.len] = '\0';
    v = pm_json_value(buf, "variant");
    if (v != NULL && strncmp(v, "\"expert\"", 8) == 0) {
        noisy = 0;
    } else if (v != NULL && strncmp(v, "\"noisy\"", 7) == 0) {
        noisy = 1;
    } else {
        return pm_fail(error, AUGUR_STATUS_INVALID_ARGUMENT, "config.variant must be \"expert\" or \"noisy\"");
    }
    v = pm_json_value(buf, "seed");
    seed = v != NULL ? strtoull(v, &end, 10) : 0;
    if (v == NULL || end == v) {
        return pm_fail(error, AUGUR_STATUS_INVALID_ARGUMENT, "config.seed must be a non-negative integer");
    }
    d = (PointMassDemo*)calloc(1, sizeof *d);
    if (d == NULL) {
        return pm_fail(error, AUGUR_STATUS_ERROR, "out of memory");
    }
    d->noisy = noisy;
    d->sigma = noisy ? 0.5 : 0.1;
    d->rng = (uint64_t)seed ^ 0x64656D6Fu; /* "demo" */
    *instance_out = d;
    *vtable_out = &pm_demo_vtable;
    return AUGUR_STATUS_OK;
}

static const AugurDemonstratorFactory pm_demonstrator = {
    (uint32_t)sizeof(AugurDemonstratorFactory),
    AUGUR_STR_LIT("{\"variants\":[\"expert\",\"noisy\"],\"default_variant\":\"expert\","
                  "\"description\":\"PD controller toward the goal with Gaussian action noise\",\"env_config\":{}}"),
    NULL,
    pm_demo_create,
};

/* ---- the factory and the entry point ------------------------------------------------------ */

static AugurStatus pm_create(const AugurEnvFactory* factory, AugurStr config, AugurInstance* instance_out,
                             const AugurEnvVtable** vtable_out, const AugurWriter* error) {
    PointMass* pm;
    AugurStatus st;
    (void)factory; /* one factory, no user_data */
    if (instance_out == NULL || vtable_out == NULL) {
        return pm_fail(error, AUGUR_STATUS_INVALID_ARGUMENT, "null out pointer");
    }
    if ((st = pm_check_json_object("config", config, error)) != AUGUR_STATUS_OK) {
        return st; /* any JSON object is accepted; this env has nothing to configure */
    }
    pm = (PointMass*)calloc(1, sizeof *pm);
    if (pm == NULL) {
        return pm_fail(error, AUGUR_STATUS_ERROR, "out of memory");
    }
    pm_reset_state(pm, 0); /* valid before the first reset */
    *instance_out = pm;
    *vtable_out = &pm_vtable;
    return AUGUR_STATUS_OK;
}

static const AugurEnvFactory pm_env_factories[1] = {{
    (uint32_t)sizeof(AugurEnvFactory),
    AUGUR_STR_LIT(PM_ID),
    AUGUR_STR_LIT(PM_VERSION),
    AUGUR_STR_LIT("2-D point mass reaching a goal in [-1,1]^2 (example C plugin)"),
    NULL,
    pm_create,
    &pm_demonstrator, /* ABI 1.1: optional, NULL for none */
}};

static const AugurPluginDescriptor pm_descriptor = {
    AUGUR_ABI_MAJOR,
    AUGUR_ABI_MINOR,
    (uint32_t)sizeof(AugurPluginDescriptor),
    AUGUR_STR_LIT(PM_PLUGIN_NAME),
    AUGUR_STR_LIT(PM_VERSION),
    pm_env_factories,
    sizeof pm_env_factories / sizeof pm_env_factories[0],
    NULL,
    0,
};

AUGUR_EXPORT const AugurPluginDescriptor* augur_plugin_entry(void) {
    return &pm_descriptor;
}
