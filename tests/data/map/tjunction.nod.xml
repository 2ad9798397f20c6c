<nodes>
  <node id="T" x="0" y="0" type="priority"/>
  <node id="W" x="-150" y="0"/>
  <node id="E" x="150" y="0"/>
  <node id="S" x="0" y="-120"/>
</nodes>
