"""Walking a package's import graph ({module: modules it imports}) for a cycle."""


def assert_no_cycle(graph: dict) -> None:
    """AssertionError naming the first cycle found, as 'a -> b -> a'."""
    done, path = set(), []

    def visit(node):
        assert node not in path, f"import cycle: {' -> '.join(path + [node])}"
        if node in done:
            return
        path.append(node)
        for dep in sorted(graph.get(node, ())):
            visit(dep)
        path.pop()
        done.add(node)

    for node in sorted(graph):
        visit(node)
