<nodes>
  <node id="A" x="0" y="0"/>
  <node id="B" x="200" y="0"/>
</nodes>
