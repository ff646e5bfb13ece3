"""Speed benchmarks behind ``ppf bench``: each module measures one part and returns a dict."""
