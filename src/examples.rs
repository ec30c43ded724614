//! The examples that end each subcommand's long help (`tson COMMAND --help`), in one table so that
//! they can be checked together: every subcommand has one or two, each parses as the command line
//! it shows (tests below), and each runs (tests/help_examples.rs runs them in one folder, in the
//! order in which they build on each other, with the few input files they name written first).
//!
//! The examples use only what earlier ones write, and these inputs: `dirs.csv` (a header
//! theta_i,phi_i,theta_r,phi_r and rows of degrees), `line.csv` (a profile, `x,z`) and `rig.toml`
//! (a rig whose devices are `lamp`, `stage` and `spectro`, as in docs/drivers.md).

/// (command path, example command lines): the path is the subcommand's names after `tson`.
pub const EXAMPLES: &[(&str, &[&str])] = &[
    ("eval", &["tson eval --sigma 0.3524 --k 0.0268 --normalized dirs.csv", "tson eval --sigma 0.3524 --k 0.0268 dirs.csv > points.csv"]),
    (
        "grid",
        &["tson grid --sigma 0.3524 --k 0.0268 --theta-i 0:80:9 --phi-i 180:180:1 --theta-r 0:80:9 --phi-r 0:180:2 --out grid.npy"],
    ),
    ("fit-points", &["tson fit-points points.csv", "tson fit-points --model auto --backend gpu points.csv"]),
    ("fit", &["tson fit brick --out brick-maps", "tson fit brick --out brick-rgb --rgb --model auto --backend cpu"]),
    ("simulate", &["tson simulate --preset brick --size 32 --out brick", "tson simulate --preset smooth-tile --size 32 --views 40 --noise 0 --out tile"]),
    ("plan", &["tson plan --paper", "tson plan --faces 12 --incident 37.4,180 --json --out plan12.json"]),
    ("plan next", &["tson plan next brick --count 3 --backend cpu", "tson plan next brick --maps brick-maps --faces 40 --json"]),
    ("captures", &["tson captures init photos --directions photos.csv --width-mm 50 --height-mm 50", "tson captures check brick"]),
    ("captures init", &["tson captures init photos --directions photos.csv --width-mm 50 --height-mm 50 --force"]),
    ("captures check", &["tson captures check photos --plot coverage.png"]),
    ("captures convert", &["tson captures convert brick --out brick-exr"]),
    ("export", &["tson export brick-maps --to mitsuba --out brick-mitsuba", "tson export brick-maps --to gltf --out brick-gltf"]),
    ("fit-many", &["tson fit-many brick tile --out many --local 2", "tson fit-many sets/* --out many --scheduler tcp://head:8786"]),
    ("profile", &["tson profile line.csv", "tson profile --json line.csv"]),
    ("texture", &["tson texture brick --out brick-texture > texture.json"]),
    ("report", &["tson report brick-maps --out brick-report", "tson report brick-maps tile points.csv --out report --backend cpu"]),
    ("instrument", &["tson instrument pr --port links/spectro identify", "tson instrument smc100 --port links/stage --address 1 home"]),
    ("instrument pr", &["tson instrument pr --port links/spectro identify", "tson instrument pr --port links/spectro --json measure"]),
    ("instrument pr identify", &["tson instrument pr --port links/spectro identify"]),
    ("instrument pr measure", &["tson instrument pr --port links/spectro measure --json"]),
    ("instrument smc100", &["tson instrument smc100 --port links/stage --address 1 home", "tson instrument smc100 --port links/stage --address 1 position"]),
    ("instrument smc100 home", &["tson instrument smc100 --port links/stage --address 1 home"]),
    ("instrument smc100 move", &["tson instrument smc100 --port links/stage --address 1 move -45"]),
    ("instrument smc100 position", &["tson instrument smc100 --port links/stage --address 1 position --json"]),
    ("instrument grbl", &["tson instrument grbl --port links/lamp home", "tson instrument grbl --port links/lamp move X=45"]),
    ("instrument grbl status", &["tson instrument grbl --port links/lamp status"]),
    ("instrument grbl home", &["tson instrument grbl --port links/lamp home"]),
    ("instrument grbl move", &["tson instrument grbl --port links/lamp move X=20"]),
    ("sim-devices", &["tson sim-devices --rig rig.toml --dir links --rig-out sim.toml --speed 100"]),
    ("acquire", &["tson acquire --plan plan12.json --rig sim.toml --out run"]),
    (
        "render",
        &[
            "tson render brick-maps --light 60,180 --view 30,0 --out relit.png",
            "tson render brick-maps --light 45,180 --view 45,0 --size 256 --resample bicubic --out mirror.png",
        ],
    ),
    ("view", &["tson view brick-maps --port 0"]),
    ("demo", &["tson demo --size 32 --out demo"]),
    ("bench", &["tson bench --quick", "tson bench --markdown BENCHMARKS.md --plot benchmarks/speed-error.png --json benchmarks/bench.json"]),
    ("bench grid", &["tson bench grid --values 100000 --repeats 1"]),
    ("bench fit", &["tson bench fit --texels 2000 --cpu-texels 200 --repeats 1 --scipy-texels 0 --noise 0.01"]),
    ("bench job", &["tson bench job --size 32 --repeats 1"]),
    ("bench plan", &["tson bench plan --size 16 --budget 30 --json plan-bench.json --plot plan-error.png"]),
    ("kernel", &["tson kernel --out paper69.wgsl", "tson kernel --design brick --rgb --weights --out brick-rgb.wgsl"]),
];

/// The examples of the subcommand at `path`, as its long help ends with them.
pub fn help_text(examples: &[&str]) -> String {
    let mut text = String::from("Examples:");
    for e in examples {
        text += "\n  $ ";
        text += e;
    }
    text
}

/// `command` with every subcommand's examples after its long help.
pub fn attach(command: clap::Command) -> clap::Command {
    fn walk(command: clap::Command, path: &str) -> clap::Command {
        let names: Vec<String> = command.get_subcommands().map(|s| s.get_name().to_string()).collect();
        let mut command = command;
        for name in names {
            let here = if path.is_empty() { name.clone() } else { format!("{path} {name}") };
            command = command.mut_subcommand(&name, |sub| {
                let sub = match EXAMPLES.iter().find(|(p, _)| *p == here) {
                    Some((_, examples)) => sub.after_long_help(help_text(examples)),
                    None => sub,
                };
                walk(sub, &here)
            });
        }
        command
    }
    walk(command, "")
}

/// The words of a shell command line as the examples write them: plain words, no quotes; a
/// redirection (`> FILE`) ends the command.
#[cfg(test)]
pub fn words(line: &str) -> Vec<&str> {
    line.split_whitespace().take_while(|w| *w != ">" && *w != "|").collect()
}
