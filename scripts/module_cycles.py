#!/usr/bin/env python3
"""Fails on an import circle between the modules of a crate (issue 25): for every crate of the
workspace (the root's src/ and crates/*/src/), the modules are the files under src/ (foo.rs and
foo/mod.rs are `foo`, foo/bar.rs is `foo::bar`), and module A depends on module B when A's code
names an item of B: `use crate::...`, `use super::...`, `use self::...`, a child module's path,
or such a path in an expression (`crate::timing::ms(...)`), or a path through a module that a
`use` brought in (`use crate::cpu;` then `cpu::detect::...`). A path through a parent's
`pub use` (`crate::gpu::GpuContext`, re-exported from `gpu::context`) is followed to the module
that defines the item, so a facade `mod.rs` or `lib.rs` is no circle of its own; declaring a
child (`mod foo;`) is no dependency. Test code (`#[cfg(test)]` modules, files named tests.rs)
and comments are left out. Prints each crate's module count and dependency count, every circle
found (a strongly connected set of two modules or more, with one path round it), and exits 1
when there is one.

usage: scripts/module_cycles.py [WORKSPACE_ROOT]  (default: the folder above scripts/)
"""
import os
import re
import sys

ROOT = sys.argv[1] if len(sys.argv) > 1 else os.path.join(os.path.dirname(__file__), '..')
IDENT = r'[A-Za-z_][A-Za-z0-9_]*'


def strip(text):
    """The code without comments, string and char literals, and #[cfg(test)] modules."""
    out, i, n = [], 0, len(text)
    while i < n:
        c = text[i]
        if text.startswith('//', i):
            j = text.find('\n', i)
            i = n if j < 0 else j
        elif text.startswith('/*', i):
            depth, i = 1, i + 2
            while i < n and depth:
                if text.startswith('/*', i):
                    depth, i = depth + 1, i + 2
                elif text.startswith('*/', i):
                    depth, i = depth - 1, i + 2
                else:
                    i += 1
        elif c == 'r' and re.match(r'r#*"', text[i:i + 10]) and not re.match(r'\w', text[i - 1:i]):
            hashes = re.match(r'r(#*)"', text[i:]).group(1)
            end = text.find('"' + hashes, i + 2 + len(hashes))
            out.append('""')
            i = n if end < 0 else end + 1 + len(hashes)
        elif c == '"':
            i += 1
            while i < n and text[i] != '"':
                i += 2 if text[i] == '\\' else 1
            out.append('""')
            i += 1
        elif c == "'" and re.match(r"'(\\.|[^\\'])'", text[i:i + 4]) or text.startswith("'\\", i):
            m = re.match(r"'(\\u\{[0-9a-fA-F]+\}|\\.|[^\\'])'", text[i:])
            if m:
                out.append("' '")
                i += m.end()
            else:
                out.append(c)
                i += 1
        else:
            out.append(c)
            i += 1
    code = ''.join(out)
    # Inline test modules: drop from the attribute to the matching brace.
    while True:
        m = re.search(r'#\[cfg\(test\)\]\s*(pub(\([^)]*\))?\s+)?mod\s+' + IDENT + r'\s*\{', code)
        if not m:
            break
        depth, j = 1, m.end()
        while j < len(code) and depth:
            depth += {'{': 1, '}': -1}.get(code[j], 0)
            j += 1
        code = code[:m.start()] + code[j:]
    return code


class Crate:
    def __init__(self, src):
        self.src = src
        self.files = {}  # module path (tuple) -> file
        for dirpath, _, names in os.walk(src):
            for name in names:
                if not name.endswith('.rs'):
                    continue
                rel = os.path.relpath(os.path.join(dirpath, name), src)
                parts = rel[:-3].split(os.sep)
                if parts[-1] in ('mod', 'lib', 'main'):
                    parts = parts[:-1]
                if parts and parts[-1] == 'tests' or rel in ('main.rs',) and 'lib.rs' in names:
                    continue
                self.files[tuple(parts)] = os.path.join(dirpath, name)
        self.code = {}
        for m, f in self.files.items():
            with open(f, encoding='utf-8') as fh:
                code = strip(fh.read())
            # `#[path]` modules and `#[cfg(test)] mod x;` declarations: a tests file is skipped.
            self.code[m] = code
        self.reexports = {m: self.parse_reexports(m) for m in self.files}

    def is_module(self, path):
        return tuple(path) in self.files

    def uses(self, module):
        """Every `use` tree of the module, flattened to (path segments, alias)."""
        code = self.code[module]
        for m in re.finditer(r'\buse\s+([^;]+);', code):
            tree = normalise(m.group(1))
            for path, alias in flatten(tree):
                yield path, alias, m.start()

    def parse_reexports(self, module):
        """Name -> absolute path of the item, for the module's `pub use` items."""
        out = {}
        code = self.code[module]
        for m in re.finditer(r'\bpub(\([^)]*\))?\s+use\s+([^;]+);', code):
            tree = normalise(m.group(2))
            for path, alias in flatten(tree):
                absolute = self.absolute(module, path)
                if absolute is not None:
                    out[alias or path[-1]] = absolute
        return out

    def absolute(self, module, path):
        """The path from the crate root, or None for another crate's."""
        head = path[0]
        if head == 'crate':
            return list(path[1:])
        if head == 'self':
            return list(module) + list(path[1:])
        if head == 'super':
            base = list(module)
            while path and path[0] == 'super':
                base = base[:-1]
                path = path[1:]
            return base + list(path)
        if self.is_module(tuple(module) + (head,)):
            return list(module) + list(path)
        return None

    def target(self, path, seen=()):
        """The module that defines the item at absolute `path`."""
        mod = ()
        for k, seg in enumerate(path):
            if seg in ('self', '*', '{', ''):
                break
            if self.is_module(mod + (seg,)):
                mod = mod + (seg,)
                continue
            re_ = self.reexports.get(mod, {}).get(seg)
            if re_ is not None and (mod, seg) not in seen:
                return self.target(re_ + list(path[k + 1:]), seen + ((mod, seg),))
            break
        return mod

    def inline_spans(self, module):
        """(start, end) of every inline `mod name { ... }` of the module's file."""
        code, spans = self.code[module], []
        for m in re.finditer(r'\bmod\s+' + IDENT + r'\s*\{', code):
            depth, j = 1, m.end()
            while j < len(code) and depth:
                depth += {'{': 1, '}': -1}.get(code[j], 0)
                j += 1
            spans.append((m.start(), j))
        return spans

    def resolve(self, module, path, pos, spans):
        """`absolute`, with the `super`s that leave an inline module at `pos` dropped (they
        stay in this file's module: None then, no dependency)."""
        depth = sum(1 for a, b in spans if a <= pos < b)
        if depth and path[0] in ('super', 'self'):
            k = 0
            while k < len(path) and path[k] == 'super' and k < depth:
                k += 1
            path = path[k:]
            if not path or path[0] == 'self' or k == depth and path[0] != 'super':
                return None
        return self.absolute(module, path)

    def deps(self, module):
        out = set()
        aliases = {}  # local name -> absolute module path, for `use crate::cpu;`
        spans = self.inline_spans(module)
        for path, alias, pos in self.uses(module):
            absolute = self.resolve(module, path, pos, spans)
            if absolute is None:
                continue
            t = self.target(absolute)
            out.add(t)
            if absolute and self.is_module(tuple(absolute)):
                aliases[alias or absolute[-1]] = absolute
        # Blank (same length) the `use` items and `mod` declarations: positions stay valid.
        blank = lambda m: ' ' * len(m.group(0))
        code = re.sub(r'\buse\s+[^;]+;', blank, self.code[module])
        code = re.sub(r'\b(pub(\([^)]*\))?\s+)?mod\s+' + IDENT + r'\s*;', blank, code)
        for m in re.finditer(r'(?<![\w:])((?:' + IDENT + r'::)+' + IDENT + ')', code):
            path = m.group(1).split('::')
            if path[0] in aliases:
                absolute = aliases[path[0]] + path[1:]
            else:
                absolute = self.resolve(module, path, m.start(), spans)
            if absolute is None:
                continue
            out.add(self.target(absolute))
        out.discard(tuple(module))
        # Depending on an ancestor's own items (a facade's constants) stays an edge; the crate
        # root is a dependency only through its own items.
        return {d for d in out if d in self.files}


def normalise(tree):
    """A `use` tree with no whitespace but the single spaces around `as`."""
    tree = re.sub(r'\s+', ' ', tree).strip()
    return re.sub(r' ?(::|\{|\}|,) ?', r'\1', tree)


def flatten(tree):
    """`a::{b, c::{d as e}}` -> [(['a','b'], None), (['a','c','d'], 'e')]."""
    out = []

    def walk(prefix, t):
        if '{' in t and t.endswith('}'):
            head = t[:t.index('{')]
            inner = t[t.index('{') + 1:-1]
            pre = prefix + [s for s in head.split('::') if s]
            depth, start = 0, 0
            for i, c in enumerate(inner):
                if c == '{':
                    depth += 1
                elif c == '}':
                    depth -= 1
                elif c == ',' and depth == 0:
                    if inner[start:i]:
                        walk(pre, inner[start:i])
                    start = i + 1
            if inner[start:]:
                walk(pre, inner[start:])
            return
        alias = None
        m = re.match(r'^(.*) as (' + IDENT + r')$', t)
        if m:
            t, alias = m.group(1), m.group(2)
        segs = [s for s in t.split('::') if s]
        if segs and segs[-1] == 'self':
            segs = segs[:-1]
        if segs and segs[-1] == '*':
            segs = segs[:-1]
        out.append((prefix + segs, alias))

    walk([], tree)
    return out


def sccs(nodes, edges):
    index, low, stack, on, out, counter = {}, {}, [], set(), [], [0]

    def visit(v):
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on.add(v)
        for w in edges.get(v, ()):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            out.append(comp)

    sys.setrecursionlimit(10000)
    for v in nodes:
        if v not in index:
            visit(v)
    return out


def cycle_in(comp, edges):
    """One path round a strongly connected set, from its first module back to it."""
    comp = set(comp)
    start = sorted(comp)[0]
    prev, frontier = {start: None}, [start]
    while frontier:
        nxt = []
        for v in frontier:
            for w in sorted(edges.get(v, ())):
                if w == start:
                    path = [v]
                    while prev[path[-1]] is not None:
                        path.append(prev[path[-1]])
                    return [start] + path[::-1][1:] + [start] if len(path) > 1 else [start, v, start] if v != start else [start]
                if w in comp and w not in prev:
                    prev[w] = v
                    nxt.append(w)
        frontier = nxt
    return sorted(comp)


def name(m):
    return 'crate::' + '::'.join(m) if m else 'crate'


def main():
    roots = [os.path.join(ROOT, 'src')]
    crates = os.path.join(ROOT, 'crates')
    roots += sorted(os.path.join(crates, c, 'src') for c in os.listdir(crates)
                    if os.path.isdir(os.path.join(crates, c, 'src')))
    bad = 0
    verbose = os.environ.get('MODULE_CYCLES_VERBOSE') == '1'
    for src in roots:
        crate = Crate(src)
        edges = {m: crate.deps(m) for m in crate.files}
        n_edges = sum(len(v) for v in edges.values())
        label = os.path.relpath(src, ROOT)
        found = [c for c in sccs(sorted(crate.files), edges) if len(c) > 1]
        print(f'{label}: {len(crate.files)} modules, {n_edges} dependencies, '
              f'{len(found)} circle(s)')
        if verbose:
            for m in sorted(edges):
                print(f'  {name(m)} -> {", ".join(name(d) for d in sorted(edges[m]))}')
        for comp in found:
            bad += 1
            path = cycle_in(comp, edges)
            print('  circle: ' + ' -> '.join(name(m) for m in path)
                  + (f'  (strongly connected: {", ".join(name(m) for m in sorted(comp))})'
                     if len(comp) > len(path) - 1 else ''))
    return 1 if bad else 0


if __name__ == '__main__':
    sys.exit(main())
