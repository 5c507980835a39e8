// Flakelab paints × predefined views, a Flamenco 3 job type.
//
// Install: copy this file into the `scripts/` folder next to the Flamenco Manager executable and
// restart the Manager; the job type "Flakelab Paint Views" appears in Flamenco's add-on. Every
// Worker needs Blender with the Flakelab extension installed (its `{blender}` variable).
//
// One task per paint renders every predefined view of the default scene and its contact sheet
// (`blender --background --command flakelab render PAINT -o OUT/views`), so a bad paint fails its
// own task only. A last task exports the asset library, MaterialX, USD and the material tables of
// every paint that can be read (`export --skip-invalid`: a bad paint is named there and left out).
// It reads the paint files, not the renders, so it depends on no render task: a bad paint's failed
// render, which Flamenco would not let a dependent task pass, cannot hold the library back. The Manager cannot list a folder, so the paints are given as a list: one
// path per line, relative to `paints_dir` or absolute, or `preset:NAME`.

const JOB_TYPE = {
    label: "Flakelab Paint Views",
    description: "Render the predefined views of every paint, then export the paints' library",
    settings: [
        { key: "blender_cmd", type: "string", default: "{blender}", visible: false },
        { key: "paints_dir", type: "string", subtype: "dir_path", required: true,
          description: "Folder of the paint files (flakelab.paint/2 JSON)" },
        { key: "paints", type: "string", required: true,
          description: "The paint files to render, one per line (names in paints_dir, absolute paths, or preset:NAME)" },
        { key: "output_dir", type: "string", subtype: "dir_path", required: true,
          description: "Folder for views/<paint>/*.png, library/, materialx/, usd/ and tables/" },
        { key: "views", type: "string", default: "all", description: "all, or a comma-separated list of the predefined views" },
        { key: "size", type: "string", default: "640x480", description: "WIDTHxHEIGHT of each view" },
        { key: "samples", type: "int32", default: 32, description: "Cycles samples per pixel" },
    ],
};

function paintList(settings) {
    const out = [];
    for (const raw of String(settings.paints).split("\n")) {
        const line = raw.trim();
        if (line === "" || line.startsWith("#")) continue;
        const isAbsolute = line.startsWith("/") || /^[A-Za-z]:[\\/]/.test(line);
        out.push(line.startsWith("preset:") || isAbsolute ? line : path.join(settings.paints_dir, line));
    }
    if (out.length === 0) throw "Flakelab Paint Views: the paint list is empty";
    return out;
}

// A task name a person can read: the paint file's name without its folder and extension.
function paintLabel(paint) {
    return paint.startsWith("preset:") ? paint : path.stem(paint);
}

function flakelab(settings, args) {
    return author.Command("exec", {
        exe: settings.blender_cmd,
        args: ["--background", "--command", "flakelab"].concat(args),
    });
}

function compileJob(job) {
    const settings = job.settings;
    const paints = paintList(settings);
    const out = settings.output_dir;
    for (const paint of paints) {
        const task = author.Task(`render ${paintLabel(paint)}`, "blender");
        task.addCommand(flakelab(settings, [
            "render", paint, "-o", path.join(out, "views"),
            "--views", settings.views, "--size", settings.size, "--samples", String(settings.samples),
        ]));
        job.addTask(task);
    }
    const library = author.Task("export library", "blender");
    library.addCommand(flakelab(settings, ["export"].concat(paints, [
        "--library", path.join(out, "library", "flakelab_paints.blend"),
        "--materialx", path.join(out, "materialx"),
        "--usd", path.join(out, "usd"),
        "--exr", path.join(out, "tables"),
        "--skip-invalid",
    ])));
    job.addTask(library);
}
