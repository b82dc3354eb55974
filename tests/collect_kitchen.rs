//! The Kitchen collector is not wired in yet (src/collect/kitchen.rs is written, but the kitchen
//! plugin's rlib cannot be linked beside the AntMaze one: both define `augur_plugin_entry`).
//! Until it is, `augur collect kitchen-*` stops with a message that says so; once it is wired,
//! this test fails and should be replaced by the collection tests (determinism, episode ends,
//! the goal per row, the replay check, the shipped file).

use augur::collect;

#[test]
fn kitchen_ids_say_there_is_no_collector_yet_and_why() {
    for id in ["kitchen-complete-v0", "kitchen-partial-v0", "kitchen-mixed-v0"] {
        let e = collect::collector_for(id, None).err().expect("no Kitchen collector is wired in yet").to_string();
        assert!(e.starts_with(&format!("no collector for {id} yet: ")), "{e}");
        assert!(e.contains("src/collect/kitchen.rs") && e.contains("augur_plugin_entry"), "{e}");
    }
}
