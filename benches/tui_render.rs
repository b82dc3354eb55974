fn main() {} // placeholder until the TUI benchmark lands
