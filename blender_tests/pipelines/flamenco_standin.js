// A stand-in of Flamenco 3's job compiler runtime (the Manager runs job types in goja with the
// same globals): `author.Task(name, type)`, `author.Command(type, parameters)`,
// `task.addCommand(cmd)`, `task.addDependency(task)`, `job.addTask(task)`, `job.settings`,
// `print`, and the `path` module (join, basename, dirname, stem). Settings are filled from the
// job type's defaults and checked as the Manager checks a submitted job (required keys present,
// values of the declared type). Prints the compiled job as JSON.
//
// Usage: node flamenco_standin.js JOB_TYPE.js SETTINGS.json
"use strict";
const fs = require("fs");
const vm = require("vm");
const posix = require("path").posix;

const [script, settingsFile] = process.argv.slice(2);
const submitted = JSON.parse(fs.readFileSync(settingsFile, "utf8"));

class Task {
    constructor(name, type) {
        if (typeof name !== "string" || name === "") throw new Error("author.Task: a task needs a name");
        this.name = name;
        this.type = type || "";
        this.commands = [];
        this.dependencies = [];
    }
    addCommand(cmd) {
        if (!(cmd instanceof Command)) throw new Error(`task ${this.name}: addCommand takes an author.Command`);
        this.commands.push(cmd);
    }
    addDependency(task) {
        if (!(task instanceof Task)) throw new Error(`task ${this.name}: addDependency takes an author.Task`);
        this.dependencies.push(task);
    }
}
class Command {
    constructor(type, parameters) {
        this.type = type;
        this.parameters = parameters || {};
    }
}

const context = {
    author: { Task: (name, type) => new Task(name, type), Command: (type, parameters) => new Command(type, parameters) },
    path: {
        join: (...parts) => posix.join(...parts),
        basename: (p) => posix.basename(p),
        dirname: (p) => posix.dirname(p),
        stem: (p) => posix.basename(p, posix.extname(p)),
    },
    print: (...args) => console.error(...args),
    String, Array, Object, JSON, Math, Number, RegExp, Error,
};
vm.createContext(context);
vm.runInContext(fs.readFileSync(script, "utf8") + "\n;this.JOB_TYPE = JOB_TYPE; this.compileJob = compileJob;", context, { filename: script });

const types = { string: "string", int32: "number", float: "number", bool: "boolean" };
const settings = {};
for (const s of context.JOB_TYPE.settings) {
    if (!(s.type in types)) throw new Error(`setting ${s.key}: unknown type ${s.type}`);
    const value = s.key in submitted ? submitted[s.key] : s.default;
    if (value === undefined) {
        if (s.required) throw new Error(`setting ${s.key} is required`);
        continue;
    }
    if (typeof value !== types[s.type] || (s.type === "int32" && !Number.isInteger(value))) {
        throw new Error(`setting ${s.key}: ${JSON.stringify(value)} is not of type ${s.type}`);
    }
    settings[s.key] = value;
}
for (const k of Object.keys(submitted)) {
    if (!context.JOB_TYPE.settings.some((s) => s.key === k)) throw new Error(`setting ${k} is not one of the job type's`);
}

const job = { name: "test job", settings, metadata: {}, tasks: [], addTask(t) { this.tasks.push(t); } };
context.compileJob(job);
const out = job.tasks.map((t) => ({
    name: t.name,
    type: t.type,
    commands: t.commands.map((c) => ({ type: c.type, parameters: c.parameters })),
    dependencies: t.dependencies.map((d) => d.name),
}));
process.stdout.write(JSON.stringify({ label: context.JOB_TYPE.label, tasks: out }, null, 1));
