// A library of masking patterns for PCDT's trajectory autoencoder.
//
// A mask says which of the k history states the encoder sees (`#` kept, `.` masked, oldest
// first, the newest on the right). Built-ins run natively; the closures below are sampled on
// the script thread into a pool the sampler draws from. Load this file in the REPL (or paste
// the functions into a script) and pass any of them as `mask:` to train(...).
// Run it directly to see what each pattern does:  augur run scripts/masks.rhai

// The released code's two-level scheme (the project default).
fn released() { mask_released() }

// MAE-style: hide a fixed share of the history at random.
fn mae(ratio) { mask_random(ratio) }

// Only the newest n states: imitates the start of an episode.
fn recent(n) { mask_keep_last(n) }

// Hide one contiguous block of 1..=max states.
fn block(max) { mask_span(1, max) }

// Keep every other state, the newest always kept.
fn strided() {
    |k, rng| {
        let m = [];
        for i in 0..k { m.push((k - 1 - i) % 2 == 0); }
        m
    }
}

// Keep each state with probability p, the newest always.
fn bernoulli(p) {
    |k, rng| {
        let m = [];
        for i in 0..k { m.push(i == k - 1 || rng.chance(p)); }
        m
    }
}

// Forget everything older than a random horizon h ~ U{1..k}.
fn random_horizon() {
    |k, rng| {
        let h = rng.range(1, k);
        let m = [];
        for i in 0..k { m.push(i >= k - h); }
        m
    }
}

// A curriculum-free mixture: mostly the released scheme, sometimes short histories.
fn mixed() {
    mask_mix([[0.6, mask_released()], [0.2, mask_keep_last(1)], [0.2, bernoulli(0.5)]])
}

let k = 10;
for entry in [["released()", released()], ["mae(0.5)", mae(0.5)], ["recent(3)", recent(3)], ["block(4)", block(4)],
              ["strided()", strided()], ["bernoulli(0.3)", bernoulli(0.3)], ["random_horizon()", random_horizon()], ["mixed()", mixed()]] {
    print(`${entry[0]}:`);
    preview_mask(entry[1], k, 4);
    print("");
}
