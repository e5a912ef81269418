// Offline validation of Kubernetes manifests against the real API schemas:
//   node validate.mjs FILE.yaml...        (npm ci in this folder first)
//   node validate.mjs --self-test FILE.yaml...   also checks that broken copies fail
// 1. kubernetes-models: the JSON schemas of the Kubernetes OpenAPI spec (types,
//    required fields, enums, int32/quantity formats).
// 2. Unknown fields: those schemas allow extra properties (the API server
//    would drop them silently, or reject them with --validate=strict), so every
//    key is also checked against @kubernetes/client-node's type maps, which are
//    generated from the same OpenAPI spec. A misspelt key fails.
import fs from "node:fs";
import * as yaml from "js-yaml";
import * as k8s from "@kubernetes/client-node";

const groupPrefix = { "": "V1", apps: "V1", batch: "V1", policy: "V1", "networking.k8s.io": "V1" };

async function schemaErrors(doc) {
  if (!doc.apiVersion || !doc.kind) return ["missing apiVersion or kind"];
  const [group, version] = doc.apiVersion.includes("/") ? doc.apiVersion.split("/") : ["", doc.apiVersion];
  const mod = `kubernetes-models/${group ? group + "/" : ""}${version}/${doc.kind}`;
  let Cls;
  try {
    Cls = (await import(mod))[doc.kind];
  } catch {
    return [`no such API type ${doc.apiVersion} ${doc.kind}`];
  }
  try {
    new Cls(structuredClone(doc)).validate();
    return [];
  } catch (e) {
    return [e.message.split("\n").slice(0, 3).join("; ")];
  }
}

function unknownFields(obj, type, path, errs) {
  if (obj === null || obj === undefined) return;
  let m;
  if ((m = /^Array<(.+)>$/.exec(type))) {
    if (Array.isArray(obj)) obj.forEach((v, i) => unknownFields(v, m[1], `${path}[${i}]`, errs));
    return;
  }
  if ((m = /^\{ \[key: string\]: (.+); \}$/.exec(type))) {
    if (typeof obj === "object") for (const [k, v] of Object.entries(obj)) unknownFields(v, m[1], `${path}.${k}`, errs);
    return;
  }
  const cls = k8s[type];
  if (!cls || typeof cls.getAttributeTypeMap !== "function") return; // scalars, IntOrString, Quantity
  if (typeof obj !== "object" || Array.isArray(obj)) return;          // a type error: part 1 reports it
  const attrs = new Map(cls.getAttributeTypeMap().map((a) => [a.baseName, a.type]));
  for (const [k, v] of Object.entries(obj)) {
    if (!attrs.has(k)) errs.push(`${path || "."}${path ? "." : ""}${k}: unknown field (${type} has no such key)`);
    else unknownFields(v, attrs.get(k), path ? `${path}.${k}` : k, errs);
  }
}

function rootType(doc) {
  const group = doc.apiVersion?.includes("/") ? doc.apiVersion.split("/")[0] : "";
  const version = doc.apiVersion?.split("/").pop() ?? "";
  const v = version.charAt(0).toUpperCase() + version.slice(1);
  return k8s[`${v}${doc.kind}`] ? `${v}${doc.kind}` : null;
}

async function check(doc) {
  const errs = await schemaErrors(doc);
  const t = rootType(doc);
  if (!t) errs.push(`no client-node type for ${doc.apiVersion} ${doc.kind}`);
  else unknownFields(doc, t, "", errs);
  return errs;
}

const args = process.argv.slice(2);
const selfTest = args[0] === "--self-test";
const files = selfTest ? args.slice(1) : args;
let bad = 0;
const docs = [];
for (const f of files) {
  for (const doc of yaml.loadAll(fs.readFileSync(f, "utf8"))) {
    if (!doc) continue;
    docs.push(doc);
    const errs = await check(doc);
    const name = `${f}: ${doc.kind}/${doc.metadata?.name}`;
    if (errs.length) { bad++; console.log(`FAIL ${name}`); for (const e of errs) console.log(`       ${e}`); }
    else console.log(`ok   ${name}`);
  }
}

if (selfTest) {
  // Each broken copy must be rejected, naming the problem.
  const find = (kind) => structuredClone(docs.find((d) => d.kind === kind));
  const cases = [
    ["unknown field deep in a pod spec", "Deployment", (d) => { d.spec.template.spec.containers[0].imagePullPolcy = "Always"; }, /imagePullPolcy: unknown field/],
    ["unknown top-level spec field", "StatefulSet", (d) => { d.spec.replica = 2; }, /spec\.replica: unknown field/],
    ["unknown field in a volume claim template", "StatefulSet", (d) => { d.spec.volumeClaimTemplates[0].spec.storageClass = "x"; }, /storageClass: unknown field/],
    ["replicas of the wrong type", "Deployment", (d) => { d.spec.replicas = "two"; }, /integer/],
    ["missing required selector", "Deployment", (d) => { delete d.spec.selector; }, /selector/],
    ["a port out of int32 / wrong type", "Service", (d) => { d.spec.ports[0].port = "grpc"; }, /integer/],
    ["an API version that does not exist", "Deployment", (d) => { d.apiVersion = "apps/v9"; }, /no such API type/],
  ];
  for (const [what, kind, mutate, expect] of cases) {
    const d = find(kind);
    if (!d) { bad++; console.log(`FAIL self-test ${what}: no ${kind} in the files`); continue; }
    mutate(d);
    const errs = await check(d);
    const caught = errs.some((e) => expect.test(e));
    if (!caught) bad++;
    console.log(`${caught ? "ok  " : "FAIL"} self-test: ${what} is ${caught ? "rejected" : "NOT rejected"}${errs.length ? ` (${errs[0]})` : ""}`);
  }
}
process.exit(bad ? 1 : 0);
